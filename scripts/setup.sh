#!/usr/bin/env bash
# Create .venv from pinned versions (requirements.lock) and fix up the ROS 2 wheels.
# Uses /opt/ros/jazzy instead of the wheels when it exists. Idempotent: a stamp
# records what was installed, and a second run with nothing changed does nothing.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
VENV="$ROOT/.venv"
SYSTEM_ROS=/opt/ros/jazzy/setup.bash

fail() { echo "setup: error: $*" >&2; exit 1; }
need() { command -v "$1" >/dev/null 2>&1 || fail "'$1' not found. $2"; }

need cmake "Install CMake >= 3.16 (Debian/Ubuntu: sudo apt install cmake)."
need make "Install make (Debian/Ubuntu: sudo apt install build-essential)."
if ! command -v cc >/dev/null 2>&1 && ! command -v gcc >/dev/null 2>&1; then
  fail "no C compiler (cc/gcc) found. Install one (Debian/Ubuntu: sudo apt install build-essential)."
fi
command -v c++ >/dev/null 2>&1 || command -v g++ >/dev/null 2>&1 || \
  fail "no C++ compiler (c++/g++) found. Install one (Debian/Ubuntu: sudo apt install build-essential)."

if [ -f "$SYSTEM_ROS" ]; then
  mode=system-ros
  lock="$ROOT/requirements-system-ros.txt"
  PYTHON=$(command -v python3) || fail "python3 not found (it comes with ROS 2 Jazzy)."
else
  mode=wheels
  lock="$ROOT/requirements.lock"
  PYTHON=""
  for candidate in python3.11 python3; do
    if command -v "$candidate" >/dev/null 2>&1 && \
       "$candidate" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
      PYTHON=$(command -v "$candidate"); break
    fi
  done
  [ -n "$PYTHON" ] || fail "Python 3.11 not found: the ROS 2 Jazzy wheels need CPython 3.11 \
(Debian 12: sudo apt install python3.11 python3.11-venv python3.11-dev; or pyenv install 3.11)."
  "$PYTHON" - <<'PY' || fail "Python 3.11 headers (Python.h) missing: install python3.11-dev."
import os, sys, sysconfig
sys.exit(not os.path.isfile(os.path.join(sysconfig.get_paths()["include"], "Python.h")))
PY
fi
"$PYTHON" -c 'import venv, ensurepip' 2>/dev/null || \
  fail "the venv module of $PYTHON is missing (Debian/Ubuntu: sudo apt install python3-venv)."

want="$mode $("$PYTHON" -c 'import sys; print(sys.version.split()[0])') $(sha256sum "$lock" | cut -d' ' -f1)"
stamp="$VENV/.uam-setup"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ] && [ -x "$VENV/bin/python" ]; then
  exit 0
fi

echo "setup: creating $VENV ($mode, $PYTHON)"
if [ "$mode" = system-ros ]; then
  # shellcheck disable=SC1090
  set +u; source "$SYSTEM_ROS"; set -u
  [ -x "$VENV/bin/python" ] || "$PYTHON" -m venv --system-site-packages "$VENV"
  "$VENV/bin/python" -m pip install --quiet -r "$lock"
  "$VENV/bin/python" -m pip install --quiet colcon-common-extensions==0.3.0 || true
else
  [ -x "$VENV/bin/python" ] || "$PYTHON" -m venv "$VENV"
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check pip==24.3.1
  # --no-deps: the lock is the complete set; nothing is resolved anew.
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps -r "$lock"
  "$VENV/bin/python" "$ROOT/scripts/fix_ros_wheel_paths.py" "$VENV"
fi
"$VENV/bin/python" -c 'import rclpy, mujoco, numpy, scipy, rosbags, mcap, matplotlib' || \
  fail "the new venv cannot import rclpy/mujoco/numpy/scipy/rosbags/mcap/matplotlib"
echo "$want" > "$stamp"
echo "setup: $VENV ready"
