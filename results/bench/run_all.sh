#!/usr/bin/env bash
# The exact commands that produced results/bench/ (run from the repository root, with .venv/bin on PATH).
# Timings are from a shared 2-core machine: read the ratios (world / floor, measured back to back in one run),
# not the absolute figures. Profiles use pyinstrument (the test extra).
set -euo pipefail
R=results/bench
mkdir -p $R
# the targets of issue 13: the world at 4 and 32 robots, each followed by the bare-pymunk floor in the same process
nice -n 10 socbots bench sim --robots 4 --seconds 120 --json --quiet > $R/sim4.json
nice -n 10 socbots bench sim --robots 32 --seconds 120 --json --quiet > $R/sim32.json
# profiles of the stepping loop (after; the *_before files were made the same way at commit 97e94c3)
nice -n 10 socbots bench sim --robots 4 --seconds 120 --no-floor --json --quiet --profile $R/profile_after_sim4.txt > /dev/null
nice -n 10 socbots bench sim --robots 32 --seconds 30 --no-floor --json --quiet --profile $R/profile_after_sim32.txt > /dev/null
nice -n 10 socbots bench language --sizes 3,5,10 --json --profile $R/profile_language.txt > /dev/null
# scaling: headless world and floor per size, one run; the node graph in lockstep, one run
nice -n 10 socbots bench sim --robots 4,8,16,32,64,100 --seconds 60 --json --quiet --plot $R/scaling_headless.png > $R/scaling_headless.json
nice -n 10 socbots bench sim --ros --lockstep --robots 4,8,12,15 --seconds 60 --json --quiet --plot $R/scaling_ros.png > $R/scaling_ros.json
# before/after of issue 13 in one alternated run (OLD_CHECKOUT: `git worktree add /tmp/old 97e94c3`, with this tree's
# scripts/socbots_tools/socbots_tools/bench_cli.py and graph_bench.py copied in)
# python results/bench/before_after.py /tmp/old > $R/before_after.json
