"""Figures of the chain DFL (docs/dfl_chains.md) on the six (XY)_a (nR)_u robots.

For each robot (n = 1, 2, 3, horizontal and vertical): a rest-to-rest plan
(:func:`uam_control.laws.dfl.chain_plan.plan_rest_to_rest`), tracked by
:class:`uam_control.laws.dfl.chain_tracking.ChainDFLTracking` on the true model
(``PlanarChainModel``, RK4 over each 1 ms zero-order-hold period) from the plan's start and
from a perturbed start (every joint off by ``PERTURBATION`` m / rad, at rest). One PNG per
robot: stroboscopic view of the chain along the rest-to-rest run, the CP path (planned and
both actual runs), and the output errors ``z_d - z`` vs time; ``summary.json`` holds the
numbers (final errors, peak forces, plan report).

``python bench/chain_dfl_figures.py --out /tmp/chain_dfl [--robots xyr xyrr ...] [--jobs 2]``
"""

from __future__ import annotations

import argparse
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from uam_common.robot_spec import load_robot  # noqa: E402
from uam_control.laws.dfl.chain_flatness import ChainFlatness  # noqa: E402
from uam_control.laws.dfl.chain_plan import plan_rest_to_rest  # noqa: E402
from uam_control.laws.dfl.chain_tracking import ChainDFLTracking  # noqa: E402

HANG = -math.pi / 2
#: robot: (q_start, q_goal, duration s, error poles 1/s, time held after T s). The
#: horizontal goals are the paper's example (Sect. VI-A) extended by a link; without
#: gravity a rest-to-rest motion must turn the links (s keeps its sign), hence the longer
#: durations for more links. The vertical ones carry the hanging chain 1 m across, 0.5 m up.
CASES = {
    "xyr": ([1.0, 1.0, 0.0], [1.0, 2.0, math.pi / 4], 4.0, 4.0, 0.2),
    "xyrr": ([1.0, 1.0, 0.0, math.pi / 8], [1.0, 2.0, 0.0, math.pi / 4], 6.0, 4.0, 0.2),
    "xyrrr": ([1.0, 1.0, 0.0, math.pi / 8, math.pi / 8],
              [1.0, 2.0, 0.0, math.pi / 4, -math.pi / 8], 20.0, 2.0, 0.2),
    "xyr_vertical": ([0.0, 0.0, HANG], [1.0, 0.5, HANG], 3.0, 6.0, 1.0),
    "xyrr_vertical": ([0.0, 0.0, HANG, 0.0], [1.0, 0.5, HANG, 0.0], 3.0, 6.0, 1.0),
    "xyrrr_vertical": ([0.0, 0.0, HANG, 0.0, 0.0], [1.0, 0.5, HANG, 0.0, 0.0], 3.0, 6.0, 1.0),
}
PERTURBATION = 0.02
PERIOD = 1e-3


def slide_box(spec):
    """The slides' travel ``[[x_min, x_max], [y_min, y_max]]`` from the robot file (m)."""
    return np.c_[spec.position_min[:2], spec.position_max[:2]]


def rk4_step(model, q, qd, tau, dt):
    """One RK4 step of the true model under a held effort."""
    n = q.size

    def f(x):
        return np.r_[x[n:], model.forward_dynamics(x[:n], x[n:], tau)]

    x = np.r_[q, qd]
    k1 = f(x)
    k2 = f(x + 0.5 * dt * k1)
    k3 = f(x + 0.5 * dt * k2)
    k4 = f(x + dt * k3)
    x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x[:n], x[n:]


def simulate(name, perturbation):
    """Plan + tracking on the true model; returns a dict of arrays and numbers."""
    q0, q1, T, poles, hold = CASES[name]
    spec = load_robot(name)
    flat = ChainFlatness.from_spec(spec)
    n = flat.n
    plan = plan_rest_to_rest(flat, q0, q1, T, effort_limit=spec.effort_limit[:2],
                             carriage_limits=slide_box(spec))
    law = ChainDFLTracking(flat, plan, poles, spec.effort_limit[:2], PERIOD, start_time=0.0)
    q = plan.q_start + perturbation * np.r_[1.0, -1.0, np.ones(n)]
    qd = np.zeros(n + 2)
    steps = int(round((T + hold) / PERIOD))
    log = {k: [] for k in ("t", "q", "z", "e", "force")}
    notes = set()
    start = time.time()
    for k in range(steps):
        out = law.update(k * PERIOD, q, qd)
        if out.note:
            notes.add(out.note.split(" at plan time")[0])
        log["t"].append(k * PERIOD)
        log["q"].append(q.copy())
        log["z"].append(flat.flat_output(q))
        log["e"].append(out.extras["z_error"][0] if "z_error" in out.extras else [np.nan] * 2)
        log["force"].append(out.effort[:2])
        q, qd = rk4_step(flat.model, q, qd, out.effort, PERIOD)
    err = q - plan.q_goal
    err[2:] = (err[2:] + math.pi) % (2 * math.pi) - math.pi
    result = {k: np.asarray(v) for k, v in log.items()}
    result.update(name=name, perturbation=perturbation, final_error=float(np.abs(err).max()),
                  final_speed=float(np.abs(qd).max()),
                  peak_force=np.abs(result["force"]).max(axis=0).tolist(),
                  clipped=law.stats["clipped"], notes=sorted(notes),
                  wall_time=time.time() - start, plan_report=plan.report.summary(),
                  xi_ends=[float(plan.xi_start[0]), float(plan.xi_goal[0])])
    return result


def chain_points(flat, q):
    """Carriage point, hinges and last CP of a configuration, shape (n + 2, 2)."""
    th = np.cumsum(q[2:])
    pts = [np.array([q[0] + flat.carriage_offset, q[1]])]
    for i in range(flat.n):
        pts.append(pts[-1] + flat.k[i] * np.array([math.cos(th[i]), math.sin(th[i])]))
    return np.array(pts)


def figure(name, runs, out_dir):
    spec = load_robot(name)
    flat = ChainFlatness.from_spec(spec)
    q0, q1, T, poles, hold = CASES[name]
    plan = plan_rest_to_rest(flat, q0, q1, T, effort_limit=spec.effort_limit[:2],
                             carriage_limits=slide_box(spec))
    exact, pert = runs
    fig, ax = plt.subplots(1, 3, figsize=(17, 5.2))
    idx = np.linspace(0, np.searchsorted(exact["t"], T) - 1, 16).astype(int)
    colors = plt.cm.viridis(np.linspace(0, 1, idx.size))
    for c, i in zip(colors, idx):
        p = chain_points(flat, exact["q"][i])
        ax[0].plot(p[:, 0], p[:, 1], "-o", color=c, ms=2.5, lw=1.2)
    ax[0].plot(exact["z"][:, 0], exact["z"][:, 1], "k:", lw=0.8)
    ax[0].set_title(f"{name}: stroboscopic view (carriage point, hinges, last CP)")
    ax[0].set_aspect("equal")
    ts = np.linspace(0, T, 600)
    zp = plan.jet(ts)[:, 0]
    ax[1].plot(zp[:, 0], zp[:, 1], "k-", lw=2.5, alpha=0.35, label="planned")
    ax[1].plot(exact["z"][:, 0], exact["z"][:, 1], "b--", lw=1, label="actual, plan start")
    ax[1].plot(pert["z"][:, 0], pert["z"][:, 1], "r-", lw=0.8,
               label=f"actual, perturbed start ({PERTURBATION:g})")
    ax[1].set_title("CP of the last link")
    ax[1].set_aspect("equal")
    ax[1].legend(fontsize=8)
    for run, style in ((pert, "-"), (exact, "--")):
        for j, lab in enumerate(("e1", "e2")):
            ax[2].semilogy(run["t"], np.abs(run["e"][:, j]) + 1e-16, style,
                           label=f"|{lab}| {'perturbed' if run is pert else 'plan start'}")
    ax[2].axvline(T, color="k", lw=0.5)
    ax[2].set_title("output errors |z_d - z| (m)")
    ax[2].set_xlabel("t (s)")
    ax[2].legend(fontsize=8)
    fig.suptitle(f"{name}: {plan.report.summary()}; poles -{poles:g}; final error "
                 f"{exact['final_error']:.1e} / {pert['final_error']:.1e} (plan / perturbed "
                 f"start); peak force {max(exact['peak_force']):.0f} / "
                 f"{max(pert['peak_force']):.0f} N", fontsize=9)
    fig.tight_layout()
    path = out_dir / f"chain_dfl_{name}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="directory for the PNGs and summary.json")
    parser.add_argument("--robots", nargs="*", default=list(CASES), choices=list(CASES))
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    tasks = [(r, p) for r in args.robots for p in (0.0, PERTURBATION)]
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        results = list(pool.map(simulate, *zip(*tasks)))
    summary = {}
    for name in args.robots:
        runs = [r for r in results if r["name"] == name]
        path = figure(name, runs, out_dir)
        summary[name] = {
            "figure": str(path), "plan": runs[0]["plan_report"], "xi_ends": runs[0]["xi_ends"],
            "poles": -CASES[name][3],
            **{f"{'plan_start' if r['perturbation'] == 0 else 'perturbed'}": {
                "final_error": r["final_error"], "final_speed": r["final_speed"],
                "peak_force": r["peak_force"], "clipped_ticks": r["clipped"],
                "notes": r["notes"], "wall_time_s": round(r["wall_time"], 1)} for r in runs}}
        print(name, json.dumps(summary[name]))
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"figures and summary.json in {out_dir}")


if __name__ == "__main__":
    main()
