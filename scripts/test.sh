#!/usr/bin/env bash
# The whole test suite, against the installed workspace, in an isolated ROS domain.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
source env.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# Each test picks its own ROS_DOMAIN_ID from a block starting here (tests/conftest.py).
export UAM_TEST_DOMAIN_BASE="${UAM_TEST_DOMAIN_BASE:-$(( (RANDOM % 8) * 25 + 10 ))}"
export MPLBACKEND=Agg
mkdir -p log
# A time budget for the whole suite (s), a guard against a hang: ~11 min on the usual
# machine; a machine ~3.4x slower (scripts/slow_machine.sh 0.6 make test) had run 76 % of
# it after 20 min (2026-12-21), lockstep tests going at its pace. SIGINT first, so that
# the fixtures stop the nodes they started.
BUDGET=${UAM_TEST_BUDGET:-2700}
started=$(date +%s)
status=0
timeout --signal=INT --kill-after=60 "$BUDGET" \
  python -m pytest -p no:cacheprovider --junitxml=log/pytest-junit.xml "$@" || status=$?
elapsed=$(( $(date +%s) - started ))
if [ "$status" -eq 124 ] || [ "$status" -eq 137 ]; then
  echo "make test: the suite exceeded its time budget of $BUDGET s (UAM_TEST_BUDGET)" >&2
  exit 1
fi
echo "make test: suite took $elapsed s (budget $BUDGET s)"
exit "$status"
