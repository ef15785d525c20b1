"""The control laws' compiled kernels against their Python references.

Each law (iterative steering, computed torque, the XYRR DFL tracking law, the generic
eq. (4)) runs its per-tick numbers as numba kernels (:mod:`uam_control.kernels`) and keeps
its Python code as the reference (``compiled=False``). Here both agree to 1e-12 on random
inputs, tick by tick, and over whole closed-loop offline runs (the DFL tick, which is
ill-conditioned, to 1e-8: see ``DFL_TOL``); and no kernel compiles in the control loop
once :func:`uam_control.kernels.compile_all` has run.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from uam_common.robot_spec import load_robot
from uam_control.kernels import control_kernels, steering_kernels as sk
from uam_control.kernels import compile_all, registered
from uam_control.kernels.jit import expected_signatures
from uam_control.kernels.dfl_kernels import OUT_SIZE, dfl_track
from uam_control.laws.computed_torque.computed_torque import ComputedTorque
from uam_control.laws.computed_torque.rest_to_rest_quintic import rest_to_rest_quintic
from uam_control.laws.dfl import DFLTracking, TrackingGains, plan_rest_to_rest
from uam_control.laws.pfl.pfl import pfl_effort
from uam_control.laws.steering import command as command_module
from uam_control.laws.steering import steering_command as sc
from uam_control.laws.steering.command import ActiveCommand
from uam_control.laws.steering.records import IterationRecord
from uam_control.models.closed_form import closed_form_model
from uam_control.models.pr_model import PRModel
from uam_control.models.xyrr_model import XYRRModel
from uam_experiments.experiment_config import load_experiment
from uam_experiments.offline_runner import run_offline

TOL = 1e-12
#: The DFL tick divides by small jets: a rounding difference of one ulp inside it (numba's
#: BLAS, scipy's OpenBLAS, and numpy's may pick different kernels, e.g. FMA ones on an
#: AVX-512 CPU) moves its outputs by up to ~5e-10 relative, and a 10 s closed loop's
#: efforts by up to ~2e-9 (measured). Where both BLAS round alike the two agree to the bit;
#: a wrong term moves them by far more than this.
DFL_TOL = 1e-8
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
RNG_SEED = 20240611

pytestmark = pytest.mark.skipif(not control_kernels.AVAILABLE, reason="numba not installed")


def entry_signatures() -> dict:
    """Signatures of every kernel the laws call from Python (helpers called only from
    other kernels, such as ``_horner``, are compiled with their callers, or not at all
    when those load from numba's cache, so their count says nothing)."""
    return {k: len(k.signatures) for k in registered() if expected_signatures(k)}


@pytest.fixture(scope="module", autouse=True)
def compiled_kernels():
    """Every kernel compiled (or loaded from the cache) before any test, as at start-up;
    yields the number of signatures of each."""
    compile_all()
    yield entry_signatures()


def close(a, b, tol=TOL) -> bool:
    """Equal shapes and every entry within ``tol`` (relative above 1), NaN where NaN."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    with np.errstate(invalid="ignore"):
        ok = (a == b) | (np.isnan(a) & np.isnan(b)) | (
            np.abs(a - b) <= tol * np.maximum(1.0, np.abs(b)))
    return a.shape == b.shape and bool(np.all(ok))


def same_note(a: str, b: str, tol=TOL) -> bool:
    """The same words, and the same numbers to ``tol`` absolute (a note may print a
    rounding-level figure, e.g. 4.44e-16 where the other computed 0)."""
    return (_NUMBER.split(a) == _NUMBER.split(b)
            and close([float(x) for x in _NUMBER.findall(a)],
                      [float(x) for x in _NUMBER.findall(b)], tol))


def same_output(c, r, tol=TOL) -> None:
    for name in ("effort", "acceleration", "reference_position", "reference_velocity"):
        assert close(getattr(c, name), getattr(r, name), tol), name
    assert (c.phase, c.iteration, c.done) == (r.phase, r.iteration, r.done)
    assert same_note(c.note, r.note, tol), (c.note, r.note)


# ----------------------------------------------------------------------- steering
def test_steering_kernel_polynomials_are_the_laws():
    assert (sk.P_COEF, sk.P1_COEF, sk.P2_COEF) == (sc.P_COEF, sc.P1_COEF, sc.P2_COEF)
    assert (sk.Q_COEF, sk.DQ_COEF) == (sc.Q_COEF, sc.DQ_COEF)
    assert (sk.H1_COEF, sk.H1D_COEF, sk.H2_COEF, sk.H2D_COEF) == (
        command_module._H1, command_module._H1D, command_module._H2, command_module._H2D)


def _command(rng, steer):
    record = IterationRecord(
        kind="contraction" if steer else "pulse", index=1, start_time=rng.uniform(0, 50),
        period=rng.uniform(0.05, 5.0), amplitude=rng.normal(0.0, 0.5), q1k=rng.normal(),
        q1k_dot=rng.normal(0.0, 0.1), q2k=rng.uniform(-4, 4), q2k_dot=rng.normal(0.0, 1.0),
        position_error=0.0, velocity_error=0.0, q1_error=0.0, planned_velocity_change=0.0,
        peak_acceleration=0.0, in_hold=False, note="")
    k2 = rng.uniform(0.5, 4.0)
    X, V = (rng.normal(0.0, 0.01), rng.normal(0.0, 0.01)) if rng.random() < 0.7 else (0.0, 0.0)
    return ActiveCommand(record, k2, X=X, V=V)


@pytest.mark.parametrize("steer", [True, False])
def test_command_tick_matches_active_command_evaluate(steer):
    rng = np.random.default_rng(RNG_SEED + steer)
    for _ in range(400):
        cmd = _command(rng, steer)
        for dt in (0.0, 1e-3, rng.uniform(1e-4, 0.1)):
            t = cmd.t0 + rng.uniform(-0.2, 1.2) * cmd.T
            ref = cmd.evaluate(t, dt)
            got = sk.command_tick(t, dt, cmd.params)
            assert close(got, ref), (t, dt)
            assert close(sk.command_tick.py_func(t, dt, cmd.params), ref)


def test_steering_effort_matches_the_models_pfl_and_the_clip():
    rng = np.random.default_rng(RNG_SEED)
    model = PRModel(m1=1.3, m2=0.8, I2=0.4, d2=0.45, friction=(0.2, 0.05))
    params = sk.pfl_parameters(model)
    for _ in range(2000):
        q2, v1, w, a = rng.uniform(-7, 7), rng.normal(0, 2), rng.normal(0, 3), rng.normal(0, 20)
        h, k2, pf = rng.choice([0.0, 5e-4]), rng.uniform(0.5, 4), rng.normal(0, 0.1)
        lim = rng.uniform(1.0, 60.0)
        out = np.empty(7)
        f, w_accel, sm, saturated = sk.steering_effort(out, q2, v1, w, a, 0.1, 0.2, 0.3, 0.4,
                                                       h, k2, pf, lim, params)
        ref = (model.pfl_force(q2 + h * w, v1 + h * a, w + h * math.sin(q2) * a / k2, a)
               if h > 0 else model.pfl_force(q2, v1, w, a))
        ref_sat = ref > lim or ref < -lim
        ref = (lim if ref > 0 else -lim) if ref_sat else ref
        assert saturated == ref_sat and close(f, ref)
        assert close(w_accel, math.sin(q2 + h * w) * a / k2 + pf * w)
        assert close(sm, math.sin(q2 + h * w))
        assert close(out, [ref, 0.0, a, 0.1, 0.2, 0.3, 0.4])


# ----------------------------------------------------------------------- computed torque
CT_ROBOTS = ["pr_full", "xyrr_full", "rr_horizontal_full"]


@pytest.mark.parametrize("robot", CT_ROBOTS)
@pytest.mark.parametrize("trajectory", ["set_point", "quintic", "callable"])
def test_computed_torque_compiled_matches_reference(robot, trajectory):
    spec = load_robot(robot)
    model, n = closed_form_model(spec), spec.n
    rng = np.random.default_rng(RNG_SEED + n)
    angular = [kind == "hinge" for kind in spec.joint_types]
    for trial in range(60):
        q0, goal = rng.normal(0, 1, n), rng.normal(0, 1, n)
        reference = None
        if trajectory == "quintic":
            reference = rest_to_rest_quintic(q0, goal, rng.uniform(0.5, 5), rng.uniform(0, 2))
        elif trajectory == "callable":
            quintic = rest_to_rest_quintic(q0, goal, 3.0, 0.0)
            reference = lambda t, f=quintic: tuple(np.array(x) for x in f(t))  # noqa: E731
        gains = rng.uniform(1, 100), rng.uniform(1, 20), rng.uniform(0.5, 50)
        laws = [ComputedTorque(model, goal, *gains, angular=angular, reference=reference,
                               compiled=c) for c in (True, False)]
        for _ in range(5):
            t = rng.uniform(0, 6)
            q, qd = q0 + rng.normal(0, 0.3, n), rng.normal(0, 0.5, n)
            if trial % 10 == 0:     # at the goal: done, phase hold
                q, qd = goal.copy(), np.zeros(n)
            same_output(laws[0].update(t, q, qd), laws[1].update(t, q, qd))
        bad = q.copy()
        bad[0] = math.nan
        same_output(laws[0].update(0.0, bad, qd), laws[1].update(0.0, bad, qd))
        same_output(laws[0].update(0.0, q[:-1], qd), laws[1].update(0.0, q[:-1], qd))


# ----------------------------------------------------------------------- pfl (eq. 4)
def test_pfl_effort_compiled_matches_reference():
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(2000):
        n = int(rng.integers(1, 6))
        A = rng.normal(size=(n, n))
        M, h = A @ A.T + n * np.eye(n), rng.normal(size=n)
        perm, m = rng.permutation(n), int(rng.integers(1, n + 1))
        ia, iu = np.sort(perm[:m]), np.sort(perm[m:])
        a = list(rng.normal(size=m))
        assert close(pfl_effort(M, h, ia, iu, a, compiled=True),
                     pfl_effort(M, h, ia, iu, a, compiled=False))
    with pytest.raises(np.linalg.LinAlgError):    # singular M_uu: the reference's error
        pfl_effort(np.zeros((2, 2)), np.zeros(2), [0], [1], [1.0], compiled=True)


# ----------------------------------------------------------------------- DFL tracking
XYRR = XYRRModel.from_spec(load_robot("xyrr"))
Q0 = np.array([1.0, 1.0, 0.0, math.pi / 8])
QG = np.array([1.0, 2.0, 0.0, math.pi / 4])


@pytest.fixture(scope="module")
def dfl_plan():
    return plan_rest_to_rest(XYRR, Q0, QG, 10.0)


def _dfl_pair(plan, **kwargs):
    gains = TrackingGains.from_poles(2.0)
    return [DFLTracking(XYRR, plan, gains, start_time=0.0, compiled=c, **kwargs)
            for c in (True, False)]


def _force_compensator(law, t, xi):
    """Make ``xi`` the compensator state the law uses at its tick at ``t``."""
    law._xi, law._t_last, law._t_pred, law._xi_pred = list(xi), t - 1e-3, t, list(xi)


def test_dfl_tick_compiled_matches_reference_on_random_states(dfl_plan):
    rng = np.random.default_rng(RNG_SEED)
    laws = _dfl_pair(dfl_plan)
    for _ in range(500):
        s = rng.uniform(0.0, 9.99)
        q, qd, xi, _ = dfl_plan.state_scalar(s)
        q = np.array(q) + rng.normal(0, 1e-3, 4)
        qd = np.array(qd) + rng.normal(0, 1e-3, 4)
        xi = np.array(xi) * (1.0 + rng.normal(0, 1e-2, 4))
        for law in laws:
            law.reset()
            _force_compensator(law, s, xi)
        c, r = (law.update(s, q, qd) for law in laws)
        same_output(c, r, DFL_TOL)
        assert close(c.extras["z_error"], r.extras["z_error"], DFL_TOL)
        assert close(c.extras["v"], r.extras["v"], DFL_TOL)
        assert close(c.extras["psi"], r.extras["psi"], DFL_TOL)
        assert close(laws[0]._xi_pred, laws[1]._xi_pred, DFL_TOL)


def test_dfl_kernel_reports_singular_data_and_the_law_stops_as_the_reference(dfl_plan):
    laws = _dfl_pair(dfl_plan)
    q, qd, xi, _ = dfl_plan.state_scalar(2.0)
    args = (laws[0]._kernel_params, dfl_plan._P, laws[0]._M, *q, *qd)
    grid = laws[0]._anchor_grid()
    work = laws[0]._work
    _, status, _ = dfl_track(np.empty(OUT_SIZE), *args, *xi, 2.0, *grid, work)
    assert status == 0
    _, status, _ = dfl_track(np.empty(OUT_SIZE), *args, xi[0], math.nan, xi[2], xi[3], 2.0,
                             *grid, work)
    assert status == 1
    for law in laws:   # overflowing jets: non-finite effort, singular hold, as the reference
        _force_compensator(law, 2.0, [xi[0], 1e300, 1e300, 1e300])
    c, r = (law.update(2.0, q, qd) for law in laws)
    same_output(c, r)
    assert r.phase == "singular_hold"


def test_dfl_clip_and_tracking_lost_match_reference(dfl_plan):
    laws = _dfl_pair(dfl_plan, effort_limit=(0.05, 0.05, 0.0, 0.0), tracking_error_limit=0.01)
    q, qd, _, _ = dfl_plan.state_scalar(3.0)
    c, r = (law.update(3.0, q, qd) for law in laws)
    same_output(c, r, DFL_TOL)
    assert "clipped" in r.note
    far = np.array(q) + np.array([0.5, 0.0, 0.0, 0.0])
    c, r = (law.update(3.001, far, qd) for law in laws)
    same_output(c, r, DFL_TOL)
    assert r.phase == "tracking_lost"


# ----------------------------------------------------------------------- closed loop
def _experiment(name, duration=None):
    experiment = load_experiment(f"config/experiments/{name}.yaml")
    if duration is None:
        return experiment
    values = dict(experiment.values)
    values["experiment.duration"] = duration
    return dataclasses.replace(experiment, values=values)


def _run(experiment, compiled, monkeypatch):
    monkeypatch.setattr(control_kernels, "COMPILED", compiled)
    return run_offline(experiment, record_every=5)


@pytest.mark.parametrize("name, duration", [("pr_setpoint", None), ("xyrr_dfl", None),
                                            ("pr_fault", 1.5)])
def test_closed_loop_run_compiled_matches_reference(name, duration, monkeypatch,
                                                    compiled_kernels):
    """Whole offline runs: steering (pr_setpoint), DFL tracking (xyrr_dfl) and computed
    torque (pr_fault until shortly after its fault at 1 s) on the kernels and on the
    references give the same positions and efforts; no kernel compiled meanwhile."""
    experiment = _experiment(name, duration)
    compiled = _run(experiment, True, monkeypatch)
    reference = _run(experiment, False, monkeypatch)
    tol = DFL_TOL if name == "xyrr_dfl" else TOL
    assert compiled.position.shape == reference.position.shape
    assert close(compiled.position, reference.position, tol)
    assert close(compiled.effort, reference.effort, tol)
    assert compiled.phases == reference.phases
    assert compiled.goal_success == reference.goal_success
    laws = {phase[1] for phase in compiled.phases}
    expected = {"pr_setpoint": "iterative_steering", "xyrr_dfl": "dfl_tracking",
                "pr_fault": "computed_torque"}[name]
    assert expected in laws, laws
    assert entry_signatures() == compiled_kernels
