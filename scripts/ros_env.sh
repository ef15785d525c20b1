# Sourced by env.sh and the build: the ROS 2 + venv environment, without the workspace.
_uam_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [ -f /opt/ros/jazzy/setup.bash ]; then
  set +u; source /opt/ros/jazzy/setup.bash; set -u 2>/dev/null || true
fi
if [ ! -x "$_uam_root/.venv/bin/python" ]; then
  echo "uam: no .venv yet; run 'make build' first" >&2
  return 1
fi
set +u; source "$_uam_root/.venv/bin/activate"; set -u 2>/dev/null || true
if [ ! -f /opt/ros/jazzy/setup.bash ]; then
  # The wheels install ROS into the venv: make it the underlay ament and CMake search.
  case ":${AMENT_PREFIX_PATH:-}:" in *":$VIRTUAL_ENV:"*) ;; *)
    export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}";; esac
  case ":${CMAKE_PREFIX_PATH:-}:" in *":$VIRTUAL_ENV:"*) ;; *)
    export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}";; esac
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
