#!/usr/bin/env bash
# Run a command on a slowed machine: a cgroup v1 CPU quota of CORES cores in total
# (e.g. 0.6 for a machine of two cores ~3.4x slower than this one), real-time tasks
# bounded to the same share. Needs root (writes /sys/fs/cgroup/cpu). The group is removed
# when the command ends.
#   scripts/slow_machine.sh 0.6 make test
set -euo pipefail
CORES=${1:?usage: scripts/slow_machine.sh CORES COMMAND...}
shift
ROOT_CG=/sys/fs/cgroup/cpu
[ -w "$ROOT_CG/cgroup.procs" ] || { echo "slow_machine: needs root and cgroup v1 at $ROOT_CG" >&2; exit 2; }
CG="$ROOT_CG/uam_slow_$$"
mkdir "$CG"
cleanup() {
  # Move what is left back to the root group so that the directory can go.
  if [ -f "$CG/cgroup.procs" ]; then
    while read -r pid; do echo "$pid" > "$ROOT_CG/cgroup.procs" 2>/dev/null || true; done < "$CG/cgroup.procs"
    rmdir "$CG" 2>/dev/null || true
  fi
}
trap cleanup EXIT
NCPU=$(nproc)
PERIOD=5000   # us: short (the quota must be >= 1000 us), so that a 1 kHz loop sees a slow CPU rather than 100 ms stalls
python3 - "$CORES" "$NCPU" "$PERIOD" "$CG" <<'PY'
import sys
cores, ncpu, period, cg = float(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
open(f"{cg}/cpu.cfs_period_us", "w").write(str(period))
open(f"{cg}/cpu.cfs_quota_us", "w").write(str(max(1000, int(cores * period))))
# SCHED_FIFO tasks are not bounded by the CFS quota: give the group the same share of
# real-time runtime (per CPU), so that FIFO is allowed but no faster.
rt_period = int(open(f"{cg}/cpu.rt_period_us").read())
open(f"{cg}/cpu.rt_runtime_us", "w").write(str(int(rt_period * min(0.95, cores / ncpu))))
PY
echo "slow_machine: $CORES of $NCPU cores (cfs quota $(cat "$CG/cpu.cfs_quota_us") us per $PERIOD us, rt $(cat "$CG/cpu.rt_runtime_us") us per $(cat "$CG/cpu.rt_period_us") us)" >&2
echo $$ > "$CG/cgroup.procs"
set +e
"$@"
status=$?
set -e
exit $status
