#!/usr/bin/env bash
# colcon build of the workspace (per-package settings in colcon.meta).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
source scripts/ros_env.sh
# Python3_EXECUTABLE: CMake must generate the interfaces for this interpreter, not another one.
colcon --log-base log build --base-paths src --event-handlers console_cohesion- summary+ \
  --cmake-args "-DPython3_EXECUTABLE=$VIRTUAL_ENV/bin/python3" 2>&1 \
  | { grep -vE "byte-compiling is disabled|^--- stderr: uam_(common|sim|control|experiments)|^---$|^$|local_setup\.\*' files" || true; }
status=${PIPESTATUS[0]}
[ "$status" -eq 0 ] || { echo "build: colcon build failed (exit $status); see log/latest_build" >&2; exit "$status"; }
test -f install/uam_msgs/share/uam_msgs/package.xml || { echo "build: uam_msgs was not installed" >&2; exit 1; }
for exe in uam_sim/lib/uam_sim/sim_node uam_control/lib/uam_control/controller_node \
           uam_control/lib/uam_control/supervisor_node uam_experiments/lib/uam_experiments/recorder_node \
           uam_experiments/lib/uam_experiments/control_loop uam_experiments/lib/uam_experiments/experiment \
           uam_experiments/lib/uam_experiments/sweep; do
  test -x "install/$exe" || { echo "build: install/$exe missing" >&2; exit 1; }
done
# The numba kernels into numba's on-disk cache beside the installed modules, so that a node
# loads them at its start-up (~0.5 s) instead of compiling them (~30 s on a cold cache).
# The same for the offline runner's compiled loop (~5 s to compile, 0.15 s to load).
( set +u; source install/setup.bash; cd /; python -c "from uam_control.kernels import compile_all
print(f'build: numba kernels compiled (or loaded from their cache) in {compile_all():.1f} s')
from uam_experiments.offline_runner import warm_up_compiled_loop
print(f'build: the offline compiled loop compiled (or loaded) in {warm_up_compiled_loop():.1f} s')" )
