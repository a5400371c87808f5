#!/usr/bin/env bash
# results/scaleout/capacity: how the graph's cost grows with robots (README "Capacity"). Root for the --hosts
# rows. Run from the repository root: results/scaleout/capacity.sh (about 10 min on a shared 2-core machine).
# Each graph size runs twice, 5 and 45 simulated seconds, so the per-simulated-second CPU cost is the
# difference (start-up, imports and discovery cancel out).
set -euo pipefail
cd "$(dirname "$0")/../.."
S=.venv/bin/socbots
C=results/scaleout/capacity
mkdir -p $C
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-65}
for n in 4 8 15; do
  for s in 5 45; do
    nice -n 10 $S bench sim --ros --lockstep --robots $n --seconds $s --json > $C/graph_${n}_${s}s.json
  done
done
# 16 robots and more: refused by the graph (the radio header's sender field holds 4 bits)
nice -n 10 $S bench sim --ros --lockstep --robots 16 --seconds 5 --json > $C/graph_16.json 2> $C/graph_16.stderr || true
# the headless world alone (no DDS): the simulator's own physics and sensing cost, past the graph's cap
for n in 4 16 32 100; do
  nice -n 10 $S bench sim --robots $n --seconds 30 --json --quiet > $C/headless_${n}.json
done
# across hosts: 4 and 8 robots on 4 robot hosts, the one-host figure beside each
nice -n 10 $S bench sim --ros --lockstep --robots 4 --seconds 45 --hosts 4 --json > $C/hosts4_robots4.json
nice -n 10 $S bench sim --ros --lockstep --robots 8 --seconds 45 --hosts 4 --json > $C/hosts4_robots8.json
nice -n 10 $S bench sim --ros --lockstep --robots 4 --seconds 45 --hosts 4 --delay-ms 2 --json > $C/hosts4_robots4_2ms.json
nice -n 10 $S bench sim --ros --lockstep --robots 4 --seconds 10 --hosts 4 --loss 5 --json > $C/hosts4_robots4_loss5.json
