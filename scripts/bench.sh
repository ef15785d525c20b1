#!/usr/bin/env bash
# make bench: speed and robustness figures into bench/results.json (see bench/run_all.py).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
source env.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
python bench/run_all.py "$@"
