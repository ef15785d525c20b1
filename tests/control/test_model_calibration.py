"""Identification of the model's mass and inertia scales (estimation.model_calibration).

Truth: the closed-form dynamics of the robot file's true numbers integrated by
``scipy.integrate.solve_ivp`` under known efforts; the calibration is given the model
with every mass and inertia off (as ``model.mass_scale`` / ``model.inertia_scale`` make
it) and must find the factors back. A failing actuator (delivering less than it is sent)
must not bias the estimate once it is reported.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from uam_common.robot_spec import load_robot
from uam_control.estimation.model_calibration import CalibrationSettings, ModelCalibration
from uam_control.models.closed_form import closed_form_model

from testing import calibration_state

DT = 1e-3


def effort(t):
    """Smooth, rich efforts for xyrr_full (N, N, N m, N m)."""
    return np.array([30 * np.sin(2.1 * t), 25 * np.cos(1.7 * t + 0.3),
                     2.0 * np.sin(3.1 * t + 1.0), 0.8 * np.cos(2.9 * t)])


def simulate(robot, duration, delivered=lambda t, u: u, q0=(1.0, 1.0, 0.2, 0.4)):
    """``(t_k, q_k, qdot_k, u_k)`` every DT, ``u_k = effort(t_k)`` sent over [t_k, t_k+1]
    (zero-order hold) and delivered as ``delivered(t_k, u_k)``."""
    model = closed_form_model(robot)
    n = robot.n
    x = np.concatenate([q0, np.zeros(n)])
    out = []
    for k in range(int(round(duration / DT)) + 1):
        t0 = k * DT
        u = effort(t0)
        out.append((t0, x[:n].copy(), x[n:].copy(), u))
        applied = delivered(t0, u)

        def rhs(_t, s):
            return np.concatenate([s[n:], model.acceleration(s[:n], s[n:], applied)])

        x = solve_ivp(rhs, (t0, t0 + DT), x, rtol=1e-11, atol=1e-12).y[:, -1]
    return out


@pytest.fixture(scope="module")
def truth():
    return load_robot("xyrr_full")


@pytest.fixture(scope="module")
def motion(truth):
    return simulate(truth, 1.5)


def believed(robot, mass_scale, inertia_scale):
    return robot.with_changes(link_mass=robot.link_mass * mass_scale,
                              link_inertia=robot.link_inertia * inertia_scale)


def feed(calibration, states, known=None, after=None):
    """``states[k] = (t, q, qdot, u)``: u is what was sent over [t_k, t_k+1]."""
    sent = np.zeros(len(states[0][1]))
    for k, (t, q, qd, u) in enumerate(states):
        mask = np.ones(q.shape, dtype=bool) if known is None else known(t)
        calibration.update(t, q, qd, sent, mask)
        if after is not None:
            after(t)
        sent = u


def test_masses_and_inertias_10_percent_low_are_found_back_as_one_factor(truth, motion):
    calibration = ModelCalibration(believed(truth, 0.9, 0.9))
    feed(calibration, motion)
    estimate = calibration.estimate()
    assert estimate.common and estimate.applied
    assert estimate.mass == pytest.approx(1 / 0.9, rel=1e-6)
    scaled = calibration.calibrated(believed(truth, 0.9, 0.9))
    np.testing.assert_allclose(scaled.link_mass, truth.link_mass, rtol=1e-6)
    np.testing.assert_allclose(scaled.link_inertia, truth.link_inertia, rtol=1e-6)


def test_masses_and_inertias_off_in_opposite_directions_get_a_factor_each(truth, motion):
    calibration = ModelCalibration(believed(truth, 0.9, 1.1))
    feed(calibration, motion)
    estimate = calibration.estimate()
    assert not estimate.common
    assert estimate.mass == pytest.approx(1 / 0.9, rel=1e-5)
    assert estimate.inertia == pytest.approx(1 / 1.1, rel=1e-4)


def test_the_true_model_is_kept(truth, motion):
    calibration = ModelCalibration(truth)
    feed(calibration, motion)
    estimate = calibration.estimate()
    assert abs(estimate.mass - 1.0) < 1e-6 and not estimate.applied
    assert calibration.calibrated(truth) is truth


def test_at_rest_nothing_is_estimated(truth):
    calibration = ModelCalibration(believed(truth, 0.9, 0.9))
    q = np.array([1.0, 1.0, 0.2, 0.4])
    for k in range(2000):
        calibration.update(k * DT, q, np.zeros(4), np.zeros(4), np.ones(4, dtype=bool))
    assert calibration.estimate() is None


def test_rows_wait_for_the_lag_before_they_count(truth, motion):
    lag = CalibrationSettings().lag
    calibration = ModelCalibration(believed(truth, 0.9, 0.9))
    feed(calibration, [s for s in motion if s[0] <= lag + 1e-9])
    assert calibration.rows == 0


def test_a_failed_actuator_reported_within_the_lag_leaves_no_trace(truth):
    """q3 delivers nothing from 0.8 s on while it is sent its effort; the controller learns
    of it 0.1 s later (the supervisor's isolation and reaction)."""
    onset, told = 0.8, 0.9
    lost = simulate(truth, 1.5, delivered=lambda t, u: u * np.array(
        [1.0, 1.0, 0.0 if t >= onset - 1e-12 else 1.0, 1.0]))

    def run(report: bool):
        calibration = ModelCalibration(believed(truth, 0.9, 0.9))
        state = {"done": False}

        def after(t):
            if report and not state["done"] and t >= told - 1e-12:
                calibration.discard_recent([2])
                state["done"] = True

        feed(calibration, lost, known=lambda t: np.array(
            [True, True, not (report and t >= told - 1e-12), True]), after=after)
        return calibration.estimate()

    reported = run(True)
    assert reported.mass == pytest.approx(1 / 0.9, rel=1e-6)
    # Unreported, the rows of q3 after the onset (sent effort, none delivered) bias it.
    unreported = run(False)
    assert unreported is None or abs(unreported.mass - 1 / 0.9) > 1e-3


def test_time_going_back_starts_a_new_window_without_error(truth, motion):
    calibration = ModelCalibration(believed(truth, 0.9, 0.9))
    feed(calibration, motion[:600])
    rows = calibration.rows
    feed(calibration, motion[:600])   # the same times again: a reset of sim time
    assert calibration.rows >= rows
    assert calibration.estimate().mass == pytest.approx(1 / 0.9, rel=1e-6)


def test_settings_refuse_out_of_range_values():
    from uam_common.parameters import ParameterError
    from uam_common.settings import settings_from
    with pytest.raises(ParameterError, match="calibration.window"):
        settings_from(CalibrationSettings, {"calibration.window": 0.0}, "calibration.")


def test_unmodelled_friction_is_not_taken_for_a_mass_error(truth):
    # The plant has viscous friction on every joint, the model none: the rows carry
    # -b Dq, which the calibration fits beside the scales instead of into them.
    rough = truth.with_changes(viscous_friction=np.array([2.0, 2.0, 0.05, 0.05]))
    calibration = ModelCalibration(truth)
    feed(calibration, simulate(rough, 1.5))
    estimate = calibration.estimate()
    assert abs(estimate.mass - 1.0) < 1e-5 and not estimate.applied


def test_the_least_squares_kernel_is_numpys_lstsq_with_its_standard_errors():
    """normal_solve over some columns of the normal equations, against lstsq of the rows
    themselves (the other columns dropped) and the textbook standard errors; a singular
    set of columns is refused."""
    from uam_control.kernels.calibration_kernels import normal_solve
    rng = np.random.default_rng(4)
    for k, columns in ((4, [0, 1, 2, 3]), (6, [0, 1, 3, 5]), (3, [1, 2])):
        A = rng.normal(size=(40, k))
        y = A @ rng.normal(size=k) + 1e-3 * rng.normal(size=40)
        N, r, yy = A.T @ A, A.T @ y, float(y @ y)
        idx = np.array(columns, dtype=np.int64)
        for solve in (normal_solve, normal_solve.py_func):
            theta, std = np.empty(idx.size), np.empty(idx.size)
            assert solve(N, r, yy, 40, idx, theta, std)
            As = A[:, idx]
            want, rss, *_ = np.linalg.lstsq(As, y, rcond=None)
            assert np.allclose(theta, want, rtol=1e-9, atol=1e-12)
            sigma2 = float(rss[0]) / (40 - idx.size)
            assert np.allclose(std, np.sqrt(np.diag(np.linalg.inv(As.T @ As)) * sigma2),
                               rtol=1e-6)
    A = rng.normal(size=(40, 3))
    A[:, 2] = A[:, 0]                  # two columns alike: not solvable
    N = A.T @ A
    theta, std = np.empty(3), np.empty(3)
    assert not normal_solve(N, A.T @ A[:, 1], 1.0, 40, np.arange(3, dtype=np.int64), theta,
                            std)


@pytest.mark.parametrize("window, sample_period", [(0.05, 0.005), (0.02, 0.002),
                                                   (0.01, 0.005)])
def test_samples_taken_over_stretches_leave_the_calibration_as_its_updates_do(
        truth, motion, window, sample_period):
    """take_samples (what a compiled loop hands over) on stretches of 0 to 400 states,
    with no sample, one, or many windows in them: windows, rows and sums to the bit as
    update() at every state leaves them."""
    settings = CalibrationSettings(window=window, sample_period=sample_period)
    by_update, by_stretch = ModelCalibration(truth, settings), ModelCalibration(truth, settings)
    known = np.array([True, True, False, True])     # (q3's effort not known)
    held = np.zeros(truth.n)
    lengths = iter([1, 2, 0, 3, 400, 7, 1, 0, 55, 130, 4] * 10)    # (0: no state at all)
    k = 0
    while k < len(motion):
        if k < 2:       # the window opens, then one plain update
            t, q, qdot, u = motion[k]
            by_update.update(t, q, qdot, held, known)
            by_stretch.update(t, q, qdot, held, known)
            held, k = u, k + 1
            continue
        t_a, t_last, times_last = by_stretch.window_clock()
        int_tau = by_stretch._window["int_tau"].copy()
        samples = []
        for t, q, qdot, u in motion[k:k + next(lengths)]:
            by_update.update(t, q, qdot, held, known)
            int_tau += held * (t - t_last)      # (as the compiled loop keeps the window)
            t_last = t
            if not t - times_last < sample_period - 1e-9:
                samples.append((t, q, qdot, np.array(by_stretch._terms(q, qdot)),
                                int_tau.copy()))
                times_last = t
                if not t - t_a < window - 1e-9:
                    t_a, int_tau = t, np.zeros(truth.n)
            held, k = u, k + 1
        n = truth.n
        arrays = ([np.array([s[i] for s in samples]).reshape((len(samples),) + shape)
                   for i, shape in ((0, ()), (1, (n,)), (2, (n,)), (3, (4, n)), (4, (n,)))])
        assert by_stretch.take_samples(*arrays, t_last, int_tau, known)
        assert calibration_state(by_stretch) == calibration_state(by_update)
    assert by_update.rows > 0


def test_a_restored_checkpoint_is_the_calibration_as_it_was_and_its_estimate(truth, motion):
    cal = ModelCalibration(believed(truth, 1.1, 1.1))
    held = np.zeros(truth.n)
    known = np.ones(truth.n, dtype=bool)
    for t, q, qdot, u in motion[:700]:
        cal.update(t, q, qdot, held, known)
        held = u
    saved, before = cal.checkpoint(), calibration_state(cal)
    estimate = cal.estimate()
    for t, q, qdot, u in motion[700:]:
        cal.update(t, q, qdot, held, known)
        held = u
    assert calibration_state(cal) != before
    models = cal._models
    cal.restore(saved)
    assert calibration_state(cal) == before and cal._models is models
    assert cal.estimate() == estimate
