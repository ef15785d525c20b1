#!/usr/bin/env bash
# make demo: the headline experiments, each into runs/NAME (bag, summary.json, figures).
set -uo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
source env.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export MPLBACKEND=Agg
EXPERIMENTS=${UAM_DEMO_EXPERIMENTS:-"pr_setpoint xyrr_dfl pr_fault pendubot_swingup acrobot_swingup rr_fault_balance"}
status=0
mkdir -p runs
for name in $EXPERIMENTS; do
  out="runs/$name"
  rm -rf "$out"
  # Each experiment in a ROS domain of its own.
  export ROS_DOMAIN_ID=$(( (RANDOM % 90) + 110 ))
  install/uam_experiments/lib/uam_experiments/experiment "config/experiments/$name.yaml" --out "$out" \
    || status=1
done
python3 scripts/summarize_runs.py $(for n in $EXPERIMENTS; do echo "runs/$n"; done)
exit $status
