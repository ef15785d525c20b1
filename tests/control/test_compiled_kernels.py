"""The numba kernels of the momentum observer, the residual bounds, the fault detector and
monitor and the position filter equal their Python references.

Two levels: each kernel against its own Python function (``kernel.py_func``) on random
inputs, and the classes run with ``compiled=True`` against the same classes with
``compiled=False`` (every kernel replaced by its Python function) over a few hundred
samples of a simulated trajectory (MuJoCo, a computed-torque law, sensor noise and an
actuator fault, so that detections and reports happen). Both to 1e-12, relative or
absolute. And a run of the classes after :func:`compile_all` makes numba compile nothing
more (the loop never compiles).
"""

from __future__ import annotations

import copy
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from uam_common.robot_spec import load_robot
from uam_control.estimation.momentum_observer import MomentumObserver
from uam_control.estimation.position_filter import PositionFilter
from uam_control.faults.fault_monitor import FaultMonitor
from uam_control.faults.fault_settings import FaultDetectionSettings
import uam_control.kernels as kernels_package
from uam_control.kernels import (AVAILABLE, bound_kernels, compile_all, detector_kernels,
                                 filter_kernels, monitor_kernels, observer_kernels)
from uam_control.kernels.jit import expected_signatures
from uam_control.models.closed_form import closed_form_model
from uam_sim.engine import SimEngine

pytestmark = pytest.mark.timeout(300)

TOL = 1e-12
MODULES = (observer_kernels, bound_kernels, detector_kernels, monitor_kernels, filter_kernels)


def close(a, b):
    """Equal to TOL relative or absolute (booleans and ints exactly)."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape
    if a.dtype.kind in "bi" or b.dtype.kind in "bi":
        np.testing.assert_array_equal(a, b)
    else:
        np.testing.assert_allclose(a, b, rtol=TOL, atol=TOL)


# ------------------------------------------------------- random inputs per kernel
def spd(rng, n):
    """A symmetric positive definite matrix, like M(q)."""
    a = rng.normal(size=(n, n))
    return a @ a.T + n * np.eye(n)


def vec(rng, n, scale=1.0):
    return rng.normal(scale=scale, size=n)


def n_of(rng):
    return int(rng.integers(2, 6))


def _first_nonfinite(rng):
    n = n_of(rng)
    arrays = [vec(rng, n) for _ in range(3)]
    which = int(rng.integers(-1, 3))
    if which >= 0:
        arrays[which][int(rng.integers(n))] = rng.choice([math.nan, math.inf, -math.inf])
    return tuple(arrays)


def _momentum_step(rng):
    n = n_of(rng)
    return (float(rng.uniform(5e-4, 2e-3)), float(rng.uniform(5e-4, 2e-3)),
            bool(rng.integers(2)), spd(rng, n), vec(rng, n), vec(rng, n, 5.0), vec(rng, n),
            vec(rng, n), vec(rng, n), np.abs(rng.normal(size=(2, n))) + 0.1,
            rng.normal(size=(2, n)), vec(rng, n), vec(rng, n), np.zeros((3, n)))


def _moved(rng):
    n = n_of(rng)
    q, qdot = vec(rng, n), vec(rng, n)
    step = rng.choice([1e-4, 1e-2])        # both answers occur
    return q, qdot, q + vec(rng, n, step), qdot + vec(rng, n, step), 0.005, 0.02


def _part_difference(rng):
    n, m = n_of(rng), int(rng.integers(1, 4))
    return (spd(rng, n), vec(rng, n), vec(rng, n), spd(rng, n), vec(rng, n),
            int(rng.integers(m)), np.zeros((m, n, n)), np.zeros((m, n)))


def _model_error_bound(rng):
    n, m = n_of(rng), int(rng.integers(0, 4))
    return (spd(rng, n), vec(rng, n, 10.0), vec(rng, n), vec(rng, n), np.abs(vec(rng, n)),
            np.abs(vec(rng, m)), rng.normal(size=(m, n, n)), rng.normal(size=(m, n)),
            vec(rng, n, 10.0), bool(rng.integers(2)), np.zeros(n), np.zeros((n + 2, n)))


def _noise_row(rng):
    n = n_of(rng)
    M = spd(rng, n)
    return (M + 1e-6 * rng.normal(size=(n, n)), M, vec(rng, n), 1e-6, int(rng.integers(n)),
            np.zeros((n, n)))


def _noise_std(rng):
    n = n_of(rng)
    return (spd(rng, n), rng.normal(size=(n, n)), 1e-4, float(rng.choice([0.0, 1e-4])),
            rng.uniform(10.0, 100.0, n), 1e-3, np.zeros(n))


def _detector_step(rng):
    n = n_of(rng)
    return (float(rng.uniform(5e-4, 2e-3)), bool(rng.integers(2)), rng.uniform(10, 100, n),
            np.abs(vec(rng, n)), vec(rng, n, 3.0), vec(rng, n), np.abs(vec(rng, n, 0.01)),
            bool(rng.integers(2)), 0.05, 4.0, 1.5, np.abs(vec(rng, n)), np.abs(vec(rng, n)),
            np.zeros((4, n)), np.zeros((2, n), dtype=bool))


def _expected_effort(rng):
    n = n_of(rng)
    limit = rng.uniform(1.0, 5.0, n)
    limit[int(rng.integers(n))] = 0.0                # a passive joint
    stuck = np.where(rng.random(n) < 0.3, vec(rng, n), math.nan)
    tau = vec(rng, n, 5.0)
    tau[int(rng.integers(n))] = rng.choice([math.nan, 1.0])
    return tau, limit, rng.uniform(0.0, 1.0, n), stuck, np.zeros(n), np.zeros(n)


def _measured_acceleration(rng):
    n = n_of(rng)
    return vec(rng, n), vec(rng, n), float(rng.uniform(5e-4, 2e-3)), np.zeros(n)


def _end_stops(rng):
    n = n_of(rng)
    low = rng.uniform(-1.0, -0.5, n)
    high = rng.uniform(0.5, 1.0, n)
    low[0], high[0] = -math.inf, math.inf             # an unbounded joint
    q = np.where(rng.random(n) < 0.5, low + rng.uniform(0, 2e-3, n), 0.0)
    stop = np.where(rng.random(n) < 0.5, 1.05, -math.inf)
    return (1.0, q, low, high, 1e-3, rng.uniform(0.05, 0.5, n), stop,
            np.zeros(n, dtype=bool))


def _position_filter_step(rng):
    n = n_of(rng)
    return (vec(rng, n), vec(rng, n), vec(rng, n), vec(rng, n), float(rng.uniform(5e-4, 2e-3)),
            50.0, np.zeros(n))


CASES = {
    observer_kernels.first_nonfinite: _first_nonfinite,
    observer_kernels.momentum_step: _momentum_step,
    bound_kernels.moved: _moved,
    bound_kernels.part_difference: _part_difference,
    bound_kernels.model_error_bound: _model_error_bound,
    bound_kernels.noise_row: _noise_row,
    bound_kernels.noise_std: _noise_std,
    detector_kernels.detector_step: _detector_step,
    monitor_kernels.expected_effort: _expected_effort,
    monitor_kernels.measured_acceleration: _measured_acceleration,
    monitor_kernels.end_stops: _end_stops,
    filter_kernels.position_filter_step: _position_filter_step,
}


def test_the_bounds_linear_solve_is_numpys_to_rounding():
    """model_error_bound's acceleration for n > 2 (Gaussian elimination with partial
    pivoting in its scratch), against LAPACK's through numpy."""
    rng = np.random.default_rng(3)
    for n in (3, 4, 6):
        for general in (False, True):
            M = rng.normal(size=(n, n)) if general else spd(rng, n)
            f = rng.normal(size=n)
            want = np.linalg.solve(M, f)
            for solve in (bound_kernels._solve_into, bound_kernels._solve_into.py_func):
                x, work = np.empty(n), np.empty((n + 2, n))
                solve(M, f.copy(), work, x)
                assert np.allclose(x, want, rtol=1e-10, atol=1e-12 * np.abs(want).max())


def test_every_kernel_of_these_modules_has_a_random_input_case():
    kernels = {getattr(module, name) for module in MODULES for name in module.__all__}
    assert kernels == set(CASES)


@pytest.mark.parametrize("kernel", list(CASES), ids=lambda k: k.__name__)
def test_a_kernel_equals_its_python_reference_on_random_inputs(kernel):
    with np.errstate(all="ignore"):
        for seed in range(40):
            args = CASES[kernel](np.random.default_rng(seed))
            compiled_args, reference_args = copy.deepcopy(args), copy.deepcopy(args)
            got = kernel(*compiled_args)
            want = kernel.py_func(*reference_args)
            if want is None:
                assert got is None
            else:
                close(got, want)
            for a, b in zip(compiled_args, reference_args):   # outputs and in-place state
                if isinstance(a, np.ndarray):
                    close(a, b)


# ---------------------------------------------------- the classes over a trajectory
def effort_profile(n, t):
    """Several sines per joint (N, N m)."""
    amp = np.array([6.0, 3.0, 1.5, 0.6])[:n]
    f1 = np.array([0.7, 1.3, 0.9, 1.7])[:n]
    f2 = np.array([2.3, 0.4, 3.1, 1.1])[:n]
    return amp * (np.sin(2 * np.pi * f1 * t + np.arange(n)) + 0.5 * np.sin(2 * np.pi * f2 * t))


def trajectory(name, samples, fault=None, noise=(1e-4, 1e-3), seed=3):
    """``[(t, q, qdot, command held over the interval before t)]`` of an open-loop run
    with measurement noise (the first sample's command is zero)."""
    spec = load_robot(name)
    n = spec.n
    engine = SimEngine(spec)
    engine.reset(np.full(n, 0.1), np.zeros(n))
    if fault is not None:
        engine.inject_fault(*fault)
    rng = np.random.default_rng(seed)

    def measured():
        return (engine.q + noise[0] * rng.standard_normal(n),
                engine.qdot + noise[1] * rng.standard_normal(n))

    out = [(engine.time, *measured(), np.zeros(n))]
    for _ in range(samples):
        u = np.where(spec.actuated, effort_profile(n, engine.time), 0.0)
        engine.set_command(u)
        engine.step()
        out.append((engine.time, *measured(), u))
    return spec, out


@pytest.mark.parametrize("name", ["pr", "pr_full", "xyrr_full"])
def test_the_observer_sequence_equals_the_reference(name):
    spec, samples = trajectory(name, 400)
    runs = []
    for compiled in (True, False):
        observer = MomentumObserver(closed_form_model(spec), gain=50.0,
                                    friction=spec.viscous_friction, compiled=compiled)
        runs.append((observer, [observer.update(*sample) for sample in samples]))
    (fast, got), (slow, want) = runs
    close(got, want)
    assert np.max(np.abs(want)) > 0.0
    for field in ("momentum", "coriolis", "inertia", "residual"):
        close(getattr(fast, field), getattr(slow, field))


def numpy_observer(model, gain, friction, samples):
    """The observer as it was written in numpy before the kernels (an independent
    reference: the kernels' ``py_func`` is their own source): residuals per sample."""
    out, state = [], None
    for t, q, qdot, tau in samples:
        M, c, g, ct = model.momentum_terms(q, qdot)
        beta = ct - g - friction * qdot
        if state is None:
            state = dict(t=t, p=M @ qdot, beta=beta, beta_prev=None, dt_prev=0.0,
                         r=np.zeros(len(q)))
            out.append(state["r"].copy())
            continue
        dt = t - state["t"]
        if state["beta_prev"] is None:
            integral = 0.5 * dt * (state["beta"] + beta)
        else:
            h1 = state["dt_prev"]
            w0 = -dt ** 3 / (6.0 * h1 * (h1 + dt))
            w2 = dt * (2.0 * dt + 3.0 * h1) / (6.0 * (h1 + dt))
            integral = w0 * state["beta_prev"] + (dt - w0 - w2) * state["beta"] + w2 * beta
        p = M @ qdot
        de = (p - state["p"]) - dt * tau - integral
        a = np.exp(-gain * dt)
        state["r"] = a * state["r"] + (1.0 - a) * (de / dt)
        state.update(t=t, p=p, beta_prev=state["beta"], beta=beta, dt_prev=dt)
        out.append(state["r"].copy())
    return out


@pytest.mark.parametrize("name", ["pr", "pr_full", "xyrr_full"])
def test_the_compiled_observer_equals_the_numpy_formula_it_replaced(name):
    spec, samples = trajectory(name, 400, fault=None)
    model = closed_form_model(spec)
    observer = MomentumObserver(model, gain=50.0, friction=spec.viscous_friction)
    got = [observer.update(*sample) for sample in samples]
    want = numpy_observer(model, 50.0, np.asarray(spec.viscous_friction, float), samples)
    close(got, want)
    assert np.max(np.abs(want)) > 1e-3     # the residual of a noisy run is not all zero


@pytest.mark.parametrize("compiled", [True, False])
def test_the_observer_still_names_a_bad_input(compiled):
    observer = MomentumObserver(closed_form_model(load_robot("pr")), compiled=compiled)
    observer.update(0.0, [0.1, 0.2], [0.0, 0.0], [0.0, 0.0])
    for args, message in [((1e-3, [math.nan, 0.0], [0, 0], [0, 0]), "q: must be finite"),
                          ((1e-3, [0, 0], [0, math.inf], [0, 0]), "qdot: must be finite"),
                          ((1e-3, [0, 0], [0, 0], [math.nan, 0]), "tau: must be finite"),
                          ((1e-3, [0, 0, 0], [0, 0], [0, 0]), r"q: expected shape \(2,\)"),
                          ((1e-3, [0, 0], [0, 0], 0.0), r"tau: expected shape \(2,\), got"),
                          ((0.0, [0, 0], [0, 0], [0, 0]), "t: must increase"),
                          ((math.nan, [0, 0], [0, 0], [0, 0]), "t: must be a finite")]:
        with pytest.raises(ValueError, match=message):
            observer.update(*args)
    assert observer.samples == 1     # unchanged


def monitor_run(spec, samples, compiled, settings):
    monitor = FaultMonitor(spec, settings, compiled=compiled)
    reports, residuals, thresholds = [], [], []
    for t, q, qdot, u in samples:
        reports += monitor.update(t, q, qdot, u, extra_scale=np.full(spec.n, 0.01))
        residuals.append(monitor.residual)
        thresholds.append(monitor.thresholds)
    return monitor, reports, np.array(residuals), np.array(thresholds)


@pytest.mark.parametrize("name, fault", [("pr_full", ("q2", "torque_loss", 0.0, 0.15)),
                                         ("pr", None),
                                         ("xyrr_full", ("x", "torque_loss", 0.0, 0.1))])
def test_the_fault_monitor_sequence_equals_the_reference(name, fault):
    spec, samples = trajectory(name, 300, fault)
    settings = FaultDetectionSettings(position_noise=1e-4, velocity_noise=1e-3)
    fast, got_reports, got_r, got_th = monitor_run(spec, samples, True, settings)
    slow, want_reports, want_r, want_th = monitor_run(spec, samples, False, settings)
    close(got_r, want_r)
    close(got_th, want_th)
    assert [(r.joint, r.kind) for r in got_reports] == [(r.joint, r.kind) for r in want_reports]
    if fault is not None:
        assert want_reports, "the fault was not reported: the report path is not compared"
    for a, b in zip(got_reports, want_reports):
        for field in ("onset_time", "detection_time", "isolation_time", "residual",
                      "threshold", "delivered_fraction", "stuck_effort", "fit_error"):
            close(getattr(a, field), getattr(b, field))
    for field in ("bound", "demand", "noise_floor"):
        close(getattr(fast.detector, field), getattr(slow.detector, field))
    close(fast.delivered_gain, slow.delivered_gain)


def test_the_position_filter_sequence_equals_the_reference():
    _, samples = trajectory("xyrr_full", 300)
    out = []
    for compiled in (True, False):
        position_filter = PositionFilter(50.0, compiled=compiled)
        out.append([position_filter(t, q, qdot) for t, q, qdot, _ in samples])
    close(out[0], out[1])
    assert np.max(np.abs(np.array(out[0]) - np.array([s[1] for s in samples]))) > 0.0


# ------------------------------------------------------------ nothing compiles late
def test_the_package_imports_every_module_that_registers_kernels():
    # compile_all compiles what is registered, and a module registers when imported: the
    # package's import must cover the folder, whatever a node imported before. In a fresh
    # interpreter (this one may have imported any module already).
    folder = Path(kernels_package.__file__).parent
    script = (
        "import importlib, sys\n"
        "from uam_control.kernels import registered\n"
        "before = len(registered())\n"
        f"for name in {sorted(p.stem for p in folder.glob('*.py') if p.stem != '__init__')!r}:\n"
        "    importlib.import_module('uam_control.kernels.' + name)\n"
        "    if len(registered()) != before:\n"
        "        sys.exit(name + ' registers kernels and is not imported by the package')\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]


@pytest.mark.skipif(not AVAILABLE, reason="numba is not installed")
def test_after_compile_all_a_run_of_the_classes_compiles_nothing():
    assert compile_all() >= 0.0
    kernels = [getattr(module, name) for module in MODULES for name in module.__all__]
    for kernel in kernels:
        assert set(kernel.signatures) == expected_signatures(kernel), kernel.__name__
    for name in ("pr", "xyrr_full"):
        spec, samples = trajectory(name, 50)
        monitor = FaultMonitor(spec, FaultDetectionSettings(position_noise=1e-4))
        position_filter = PositionFilter(50.0)
        for t, q, qdot, u in samples:
            monitor.update(t, q, qdot, u, extra_scale=np.zeros(spec.n))
            position_filter(t, q, qdot)
    for kernel in kernels:
        assert set(kernel.signatures) == expected_signatures(kernel), kernel.__name__


@pytest.mark.parametrize("compiled", [True, False])
def test_the_observer_names_the_first_bad_field_in_order(compiled):
    # field by field, shape then finite: a NaN in q is named before a tau of a bad shape
    observer = MomentumObserver(closed_form_model(load_robot("pr")), compiled=compiled)
    with pytest.raises(ValueError, match="^q: must be finite"):
        observer.update(0.0, [math.nan, 0.0], [0.0, 0.0], 1.0)
    with pytest.raises(ValueError, match=r"^tau: expected shape \(2,\)"):
        observer.update(0.0, [0.0, 0.0], [0.0, 0.0], 1.0)
