#!/usr/bin/env bash
# results/scaleout: A_dov learning with the robots on separate hosts (network namespaces on a bridge) under
# added link delay and loss, against the same command on one host. Root. Run from the repository root:
#   results/scaleout/run_all.sh            (about 55 min of wall time on a shared 2-core machine)
# Every trial: 4 robots, 10 simulated minutes, free-running at 2x real time (in lockstep the simulator waits
# for every answer, so a link delay cannot reach the simulated run: see report.md). Two lanes run at once;
# each command its own ROS_DOMAIN_ID (the host runs are on bridges of their own anyway).
set -euo pipefail
cd "$(dirname "$0")/../.."
S=.venv/bin/socbots
R=results/scaleout
# before any file is touched: four of the six rows need a link impairment backend (and the namespaces)
.venv/bin/python -c 'import sys; from socbots_tools.hosts import impairment_unavailable as why
m = why(); m and sys.exit(f"results/scaleout/run_all.sh: {m}; nothing was run or changed")'
COMMON="forage learn --ros --reinforcement A_dov --trials 3 --minutes 10 --seed 0 --quiet --json"
PACE="--ros-args -p lockstep:=false -p rtf:=2.0"
mkdir -p $R/one_host $R/hosts_0ms $R/hosts_20ms $R/hosts_loss5 $R/hosts_20ms_loss5 $R/one_host_repeat
(
  ROS_DOMAIN_ID=61 nice -n 10 $S $COMMON --out $R/one_host $PACE > $R/one_host/stdout.json
  ROS_DOMAIN_ID=62 nice -n 10 $S $COMMON --hosts 4 --delay-ms 20 --out $R/hosts_20ms $PACE > $R/hosts_20ms/stdout.json
) &
(
  ROS_DOMAIN_ID=63 nice -n 10 $S $COMMON --hosts 4 --out $R/hosts_0ms $PACE > $R/hosts_0ms/stdout.json
  ROS_DOMAIN_ID=64 nice -n 10 $S $COMMON --hosts 4 --loss 5 --out $R/hosts_loss5 $PACE > $R/hosts_loss5/stdout.json
) &
wait
# second round: delay and loss together, and the one-host command again (free-running runs are not
# deterministic: this is the spread of one command with one seed)
ROS_DOMAIN_ID=66 nice -n 10 $S $COMMON --hosts 4 --delay-ms 20 --loss 5 --out $R/hosts_20ms_loss5 $PACE \
  > $R/hosts_20ms_loss5/stdout.json &
ROS_DOMAIN_ID=67 nice -n 10 $S $COMMON --out $R/one_host_repeat $PACE > $R/one_host_repeat/stdout.json &
wait
.venv/bin/python -m socbots_tools.scaleout_report $R > $R/table.md
