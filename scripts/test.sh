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
python -m pytest -p no:cacheprovider --junitxml=log/pytest-junit.xml "$@"
