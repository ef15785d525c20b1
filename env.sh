# source env.sh  (from the repo root, after `make build`)
# Gives a shell where rclpy, mujoco, the uam messages and the installed
# executables (install/PKG/lib/PKG/EXE, what `ros2 run PKG EXE` runs) work.
_uam_here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
source "$_uam_here/scripts/ros_env.sh" || return 1
if [ -f "$_uam_here/install/setup.bash" ]; then
  set +u; source "$_uam_here/install/setup.bash"; set -u 2>/dev/null || true
  # The executables by name too (`experiment config/experiments/NAME.yaml --out DIR`),
  # as `ros2 run PKG EXE` would find them.
  for _uam_pkg in uam_sim uam_control uam_experiments; do
    case ":$PATH:" in
      *":$_uam_here/install/$_uam_pkg/lib/$_uam_pkg:"*) ;;
      *) PATH="$_uam_here/install/$_uam_pkg/lib/$_uam_pkg:$PATH" ;;
    esac
  done
  export PATH; unset _uam_pkg
else
  echo "uam: no install/ yet; run 'make build'" >&2
fi
unset _uam_here
