#!/usr/bin/env bash
# The exact commands that produced results/language/ (run from the repository root; see report.md).
# Every output path is explicit: without --out / --outdir the commands never write into results/.
set -euo pipefail
out=results/language
socbots language trace --size 2 --seed 0 --out $out/trace_k2.json > $out/trace_k2.txt
socbots language trace --size 2 --run 2 --prior untried --cap 3000 --seed 0 > $out/trace_k2_untried_stuck.txt
socbots language table --members 2 --sizes 2,3,4,5,10,20 --runs 100 --seed 0 --quiet --out $out/table_m2.json
socbots language table --members 3 --sizes 2,3,4,5,10 --runs 100 --seed 0 --cap 2000000 --quiet --out $out/table_m3.json
socbots language table --members 2 --sizes 2,3,4,5,10 --runs 100 --seed 0 --unbiased --quiet --out $out/table_m2_unbiased.json
socbots language adapt --size 2 --runs 100 --seed 0 --quiet --out $out/adapt_k2.json
socbots language adapt --size 3 --runs 100 --seed 0 --quiet --out $out/adapt_k3.json
socbots language adapt --size 5 --runs 100 --seed 0 --quiet --out $out/adapt_k5.json
socbots language adapt --size 2 --runs 100 --seed 0 --change follower --quiet --out $out/adapt_k2_follower.json
socbots language sweep --list named --sizes 2,3,4,5 --runs 100 --seed 0 --cap 100000 --quiet --out $out/variants.json
socbots language sweep --list grid --sizes 2 --runs 500 --seed 0 --cap 5000 --quiet --out $out/variants_k2_grid.json
socbots language bench --sizes 3,5,10,20 --runs 100 --plain-runs 30 --seed 0 --cap 100000 --out $out/bench.json
socbots language plot --tables two-member=$out/table_m2.json three-member=$out/table_m3.json \
  unbiased=$out/table_m2_unbiased.json --trace $out/trace_k2.json --outdir $out
# Beyond the paper (issue 15; report.md "Beyond the paper"): bootstrapped troupes and a compositional language
socbots language bootstrap --members 3 --sizes 2,3,4,5 --runs 100 --seed 0 --quiet --out $out/bootstrap_m3.json --plot $out/bootstrap_m3.png
socbots language bootstrap --members 4 --sizes 2,3,4,5 --runs 100 --seed 0 --quiet --out $out/bootstrap_m4.json
socbots language bootstrap --members 5 --sizes 2,3,4,5 --runs 100 --seed 0 --quiet --out $out/bootstrap_m5.json --plot $out/bootstrap_m5.png
socbots language compose --directions 4 --speeds 3 --runs 100 --seed 0 --quiet --out $out/compose_4x3.json
socbots language compose --directions 4 --speeds 3 --members 3 --runs 100 --seed 0 --quiet --out $out/compose_4x3_m3.json
socbots language compose --directions 4 --speeds 3 --runs 100 --seed 0 --holdout 0 --scale 2x2,3x2,3x3,4x3,4x4,5x4,5x5 \
  --quiet --out $out/compose_scaling.json --plot $out/compose_scaling.png
socbots language compose --directions 4 --speeds 3 --runs 100 --seed 0 --follower-cue speed --cap 100000 --quiet \
  --out $out/compose_4x3_cue_speed.json
socbots language compose --directions 4 --speeds 3 --runs 100 --seed 0 --follower-cue direction --cap 100000 --quiet \
  --out $out/compose_4x3_cue_direction.json
