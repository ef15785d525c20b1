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
# A time budget for the whole suite (s): it must pass within 20 min on a machine ~3.4x
# slower than the usual one (scripts/slow_machine.sh 0.6 make test) and within 10 on the
# usual one. SIGINT first, so that the fixtures stop the nodes they started.
BUDGET=${UAM_TEST_BUDGET:-1200}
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
