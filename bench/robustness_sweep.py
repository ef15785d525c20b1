"""Robustness sweep: pr_setpoint and pr_fault under perturbations, offline (deterministic).

Categories (in the spirit of the double_pendulum benchmark's robustness scores):

* ``model_mismatch``: the controller's and the fault observer's masses and inertias off by
  +-10 % (four sign combinations) while the plant keeps the true values;
* ``unmodelled_friction``: viscous friction b1 = b2 in {0.02, 0.05} in the plant only;
* ``position_noise``: Gaussian noise of 1e-4 and 1e-3 (m, rad) on the measured positions;
* ``delay``: every command reaches the plant one control period late.

A case succeeds when the goal ends with success (errors within 1e-3 for the settle time
and the law done) within the experiment's duration, and, for pr_fault, the fault on q2 is
the only one isolated, within 50 ms of its onset; for pr_setpoint, no fault is raised.
"""

from __future__ import annotations

import itertools

from uam_control.experiment_config import load_experiment
from uam_control.offline_runner import run_offline

CASES = {
    "model_mismatch": [{"controller_node": {"model.mass_scale": m, "model.inertia_scale": i},
                        "supervisor_node": {"model.mass_scale": m, "model.inertia_scale": i}}
                       for m, i in itertools.product((0.9, 1.1), (0.9, 1.1))],
    "unmodelled_friction": [{"sim_node": {"friction": [b, b]}} for b in (0.02, 0.05)],
    "position_noise": [{"sim_node": {"position_noise": s}} for s in (1e-4, 1e-3)],
    "delay": [{"_delay": 1}],
}


def judge(name: str, result) -> tuple[bool, str]:
    if not result.goal_success:
        return False, result.goal_message
    isolated = [f.joint_name for f in result.faults]
    if name == "pr_fault":
        if isolated != ["q2"]:
            return False, f"isolated {isolated}"
        delay = result.faults[0].detection_time - 1.0
        if not 0.0 <= delay <= 0.05:
            return False, f"detected after {delay:.3f} s"
    elif isolated:
        return False, f"false alarm on {isolated}"
    return True, result.goal_message


def sweep(config_dir: str, progress=print) -> dict:
    out = {}
    for name in ("pr_setpoint", "pr_fault"):
        experiment = load_experiment(f"{config_dir}/experiments/{name}.yaml")
        for category, cases in CASES.items():
            rows = []
            for case in cases:
                overrides = {k: v for k, v in case.items() if not k.startswith("_")}
                result = run_offline(experiment, overrides=overrides,
                                     delay_steps=case.get("_delay", 0), record_every=100)
                ok, why = judge(name, result)
                rows.append({"case": case, "success": ok, "why": why,
                             "sim_time_s": result.sim_time,
                             "faults": [f.joint_name for f in result.faults]})
                progress(f"  {name:12s} {category:20s} {str(case):70.70s} "
                         f"{'ok' if ok else 'FAILED: ' + why[:60]}")
            out.setdefault(name, {})[category] = {
                "success_fraction": sum(r["success"] for r in rows) / len(rows),
                "cases": rows}
    return out
