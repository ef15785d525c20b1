#!/usr/bin/env bash
# Build the workspace into a private build/install tree (for parallel work on one
# checkout): scripts/private_build.sh DIR  ->  DIR/build, DIR/install.
# Then: source scripts/ros_env.sh && source DIR/install/setup.bash
#       UAM_INSTALL_DIR=DIR/install python -m pytest tests/...
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
DIR=${1:?usage: scripts/private_build.sh DIR}
cd "$ROOT"
source scripts/ros_env.sh
colcon --log-base "$DIR/log" build --base-paths src --build-base "$DIR/build" \
  --install-base "$DIR/install" --event-handlers console_cohesion- summary+ \
  --cmake-args "-DPython3_EXECUTABLE=$VIRTUAL_ENV/bin/python3"
