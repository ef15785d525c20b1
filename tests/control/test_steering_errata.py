"""ERRATA 1-5 (P_a R_u, Sect. VII-A) checked on the true dynamics, not on approximations.

"True reduced dynamics" below is ``q1'' = a, q2'' = sin(q2) a / k2`` (what the PFL of eq.
(4) leaves, ERRATA "Nominal PFL"), integrated by ``solve_ivp`` at tight tolerances; ERRATA 5
uses the full dynamics with friction of tests/pr_plant.py. The formulas under test come from
``uam_control.laws.steering.steering_command``; the printed (wrong) ones are written here from the paper.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import pr_plant
from uam_control.laws.steering import steering_command as sc

K2 = 2.5
BETA = 3.0 / 80080.0


def p(l):
    """Eq. (20) shape, written from the paper."""
    return 42 * l ** 5 - 105 * l ** 4 + 90 * l ** 3 - 30 * l ** 2 + 3 * l


def a_cmd(t, T, A):
    return A / T ** 2 * p(t / T) if 0.0 <= t <= T else 0.0


def one_iteration(q2k, w, T, A, q1k=0.0, v1k=0.0, t_eval=None):
    """Eq. (20) for T on the true reduced dynamics; returns the solution (y = q1, q2, v1, w)."""
    def rhs(t, x):
        a = a_cmd(t, T, A)
        return [x[2], x[3], a, math.sin(x[1]) * a / K2]
    return solve_ivp(rhs, (0.0, T), [q1k, q2k, v1k, w], t_eval=t_eval, method="DOP853",
                     rtol=1e-12, atol=1e-14, max_step=T / 200)


def printed_eq22(T, q2k, w, eta2):
    """Eq. (22) as printed: k2^2 under the square root, in the denominator."""
    return math.sqrt(T * (1 - eta2) * w / (K2 ** 2 * BETA * math.sin(2 * q2k)))


def iterate(q2, w, q2d, eta1, eta2, n, amplitude="corrected"):
    """n iterations of (20)-(22) on the true reduced dynamics (q1 returns by construction).

    Returns rows ``(T_k, A_k, peak |a|, position ratio, velocity ratio)``.
    """
    rows = []
    for _ in range(n):
        T = sc.iteration_period(q2d, q2, w, eta1)
        A = (sc.contraction_amplitude(T, q2, w, K2, eta2) if amplitude == "corrected"
             else printed_eq22(T, q2, w, eta2))
        y = one_iteration(q2, w, T, A).y[:, -1]
        rows.append((T, A, abs(A) * sc.P_MAX / T ** 2, (q2d - y[1]) / (q2d - q2), y[3] / w))
        q2, w = y[1], y[3]
    return rows


# --------------------------------------------------------------------------- building blocks
def test_polynomial_of_eq20_returns_q1_to_rest_where_it_started_and_beta_is_3_over_80080():
    l = np.linspace(0, 1, 20001)
    P1 = np.array([sc.steering_velocity(x, 1.0, 1.0) for x in l])
    from scipy.integrate import cumulative_trapezoid, trapezoid
    assert np.allclose(P1, cumulative_trapezoid(p(l), l, initial=0.0), atol=1e-9)
    assert abs(P1[-1]) < 1e-12 and abs(sc.steering_displacement(1.0, 1.0, 1.0)) < 1e-12
    assert trapezoid(P1 ** 2, l) / 2 == pytest.approx(BETA, rel=1e-6)
    assert sc.BETA == BETA
    assert sc.P_MAX == pytest.approx(np.max(np.abs(p(l))), rel=1e-6)


def test_average_acceleration_over_a_tick_makes_int_a_exact_under_a_zero_order_hold():
    T, A, dt = 0.7373, 100.0, 1e-3
    n = int(math.ceil(T / dt))
    held = [sc.average_acceleration(k * dt, dt, T, A) for k in range(n)]
    assert abs(sum(held) * dt) < 1e-12          # q1' back to its start value exactly
    sampled = [sc.steering_acceleration(k * dt, T, A) for k in range(n)]
    assert abs(sum(sampled) * dt) > 1e-6        # plain sampling leaves a residual


# --------------------------------------------------------------------------- ERRATA 1
def zeta_of_true_state(ts, y, q2k, w):
    """The nilpotent coordinates of the true state (derivation: for Phi = q2' - q2k' - (s/k2)
    q1' - (c w/k2)(t q1' - (q1 - q1k)), Phi' = (a/k2)(sin q2 - s - c w t) = a (c dq2 - s
    w^2 t^2 / 2)/k2 + ...; with dq2 ~ s (q1 - q1k)/k2 and zeta4 = k2^2 Phi / sin 2q2k this
    is the corrected last line with zeta1 = t, zeta2 = q1', zeta3 = -(q1 - q1k))."""
    q1, q2, v1, w2 = y
    s, c = math.sin(q2k), math.cos(q2k)
    phi = w2 - w - s / K2 * v1 - c * w / K2 * (ts * v1 - q1)
    return np.vstack([ts, v1, -q1, K2 ** 2 / math.sin(2 * q2k) * phi])


def nilpotent(q2k, w, T, A, corrected, ts):
    def rhs(t, z):
        return sc.nilpotent_rhs(z, a_cmd(t, T, A), q2k, w, K2, corrected=corrected)
    return solve_ivp(rhs, (0, T), [0, 0, 0, 0], t_eval=ts, method="DOP853", rtol=1e-12,
                     atol=1e-15, max_step=T / 200).y


def test_errata1_the_corrected_nilpotent_approximation_follows_the_true_dynamics():
    q2k, w, T = 0.6, 0.05, 1.0
    ts = np.linspace(0, T, 60)
    errs_corrected, ends_printed, ends_true = [], [], []
    for A in (5.0, 10.0, 20.0):
        z_true = zeta_of_true_state(ts, one_iteration(q2k, w, T, A, t_eval=ts).y, q2k, w)
        z_c = nilpotent(q2k, w, T, A, True, ts)
        z_p = nilpotent(q2k, w, T, A, False, ts)
        np.testing.assert_allclose(z_c[:3], z_true[:3], atol=1e-8)   # zeta1..3 are exact
        scale = np.max(np.abs(z_true[3]))
        errs_corrected.append(np.max(np.abs(z_c[3] - z_true[3])) / scale)
        assert np.max(np.abs(z_p[3] - z_true[3])) / scale > 0.9      # printed: no match
        ends_printed.append(z_p[3, -1])
        ends_true.append(z_true[3, -1])
        # the corrected line gives zeta4(T) = -beta A^2 / T: ERRATA 2's velocity change
        assert z_c[3, -1] == pytest.approx(-BETA * A * A / T, rel=1e-6)
    assert max(errs_corrected) < 0.05
    assert errs_corrected[0] < errs_corrected[-1]                    # a local expansion
    # As printed, the input cannot change zeta4(T) at all for commands (20) ...
    assert np.ptp(ends_printed) < 1e-9 * abs(ends_printed[0])
    # ... while the true zeta4(T) scales with A^2.
    assert ends_true[2] / ends_true[0] == pytest.approx(16.0, rel=0.05)


def test_errata1_the_corrected_line_is_the_one_of_the_errata():
    z, a, q2k, w = (0.3, -0.2, 0.1, 7.0), 2.0, 0.4, 0.3
    expected = (-K2 * w * w / (4 * math.cos(q2k)) * z[0] ** 2 - z[2] / 2) * a
    assert sc.nilpotent_rhs(z, a, q2k, w, K2)[3] == pytest.approx(expected)
    assert sc.nilpotent_rhs(z, a, q2k, w, K2, corrected=False)[3] == pytest.approx(expected / a)


# --------------------------------------------------------------------------- ERRATA 2
@pytest.mark.parametrize("q2k", [0.4, 0.7, 3.6, -0.5, 2.5])
def test_errata2_velocity_change_over_one_iteration_is_minus_beta_A2_sin2q2_over_k2_T(q2k):
    T = 1.0
    for w, tol in ((0.0, None), (0.01, 0.02)):
        errs = []
        for A in (10.0, 20.0, 40.0):
            y = one_iteration(q2k, w, T, A).y[:, -1]
            predicted = -BETA * A * A * math.sin(2 * q2k) / (K2 ** 2 * T)
            assert sc.velocity_change(A, T, q2k, K2) == pytest.approx(predicted)
            errs.append(abs((y[3] - w) / predicted - 1.0))
            assert abs(y[0]) < 1e-9 and abs(y[2]) < 1e-9   # q1, q1' back where they were
        if tol is None:
            # from rest: second order in A exactly, the relative error shrinks with A
            assert errs[0] < errs[1] < errs[2] < 2e-3
        else:
            # coasting q2 (q2' T = 0.01 rad): still the leading term
            assert max(errs) < tol


def test_errata2_corrected_amplitude_contracts_the_velocity_by_eta2_printed_39x_too_little():
    q2k, q2d, w, eta1, eta2 = 0.6, 0.65, 0.01, 0.2, 0.5      # small q2' T: leading order
    T = sc.iteration_period(q2d, q2k, w, eta1)
    A = sc.contraction_amplitude(T, q2k, w, K2, eta2)
    assert A == pytest.approx(-K2 * math.sqrt(T * (1 - eta2) * w / (BETA * math.sin(2 * q2k))))
    dw_corrected = one_iteration(q2k, w, T, A).y[3, -1] - w
    dw_printed = one_iteration(q2k, w, T, printed_eq22(T, q2k, w, eta2)).y[3, -1] - w
    assert (w + dw_corrected) / w == pytest.approx(eta2, abs=0.01)
    # the printed (22) divides A^2 by k2^4 = 39.0625: the change is 39x too small
    assert dw_corrected / dw_printed == pytest.approx(K2 ** 4, rel=0.02)


def test_errata2_printed_law_collapses_T_and_blows_up_the_acceleration():
    rows = iterate(0.5, 0.1, math.pi / 4, 0.2, 0.5, 10, amplitude="printed")
    T = [r[0] for r in rows]
    peak = [r[2] for r in rows]
    assert all(r[4] > 0.98 for r in rows)             # q2' hardly contracts
    assert T[-1] < 1e-5 * T[0]                        # T_k collapses toward 0
    assert peak[-1] > 1e8                             # ~3e8-8e8 m/s^2 after 10 iterations
    good = iterate(0.5, 0.1, math.pi / 4, 0.2, 0.5, 10)
    assert max(r[2] for r in good) < 5.0              # corrected: a few m/s^2 throughout
    assert good[-1][4] == pytest.approx(0.5, abs=0.01)


def test_errata2_sign_of_A_chosen_so_that_the_position_contracts_more_in_every_quadrant():
    """A^2 is fixed by ERRATA 2; the sign enters the odd terms. With A = -sign(cos q2k)|A|
    the passive position error contracts more than with the other sign, in all quadrants
    (random states of the contraction regions, q2' T up to ~1 rad)."""
    rng = np.random.default_rng(0)
    for trial in range(8):
        S, sigma = [(0.0, 1.0), (math.pi, -1.0), (math.pi, 1.0), (2 * math.pi, -1.0)][trial % 4]
        phid, frac, v = rng.uniform(0.4, 1.4), rng.uniform(0.25, 0.7), rng.uniform(0.05, 1.0)
        q2d, q2k, w = S + sigma * phid, S + sigma * frac * phid, sigma * v
        T = sc.iteration_period(q2d, q2k, w, 0.2)
        A = sc.contraction_amplitude(T, q2k, w, K2, 0.5)
        assert math.copysign(1.0, A) == -math.copysign(1.0, math.cos(q2k))
        ratios = []
        for amp in (A, -A):
            y = one_iteration(q2k, w, T, amp).y[:, -1]
            ratios.append((q2d - y[1]) / (q2d - q2k))
            assert y[3] / w > 0.0                      # still heading for the goal
        assert ratios[0] < ratios[1]
        assert 0.0 < ratios[0] < 0.5


# --------------------------------------------------------------------------- ERRATA 3
def test_errata3_position_contracts_by_rho1_not_eta1_and_T_ratio_is_rho1_over_eta2():
    # small errors: q2' T ~ 0.04 rad, the leading-order regime
    rows = iterate(0.70, 0.8 * (math.pi / 4 - 0.70), math.pi / 4, 0.2, 0.5, 5)   # T_1 = 1 s
    rho1 = sc.position_contraction_factor(0.2, 0.5)
    assert rho1 == pytest.approx(0.4)
    for T, A, peak, pos, vel in rows:
        assert pos == pytest.approx(rho1, abs=0.01)   # not 1 - eta1 = 0.8
        assert vel == pytest.approx(0.5, abs=0.01)
    T = [r[0] for r in rows]
    for k in range(1, len(T)):
        assert T[k] / T[k - 1] == pytest.approx(rho1 / 0.5, abs=0.02)   # 0.8: shrinks
    assert sc.period_ratio(0.2, 0.5) == pytest.approx(0.8)


def test_errata3_eta1_04_satisfies_the_papers_condition_yet_T_grows_11_per_iteration():
    assert 0.4 < 0.5                                   # the paper's eta1 < eta2
    e, w0 = 0.06, 0.03
    rows = iterate(math.pi / 4 - e, w0, math.pi / 4, 0.4, 0.5, 5)
    T = [r[0] for r in rows]
    growth = [T[k] / T[k - 1] for k in range(1, len(T))]
    assert all(g == pytest.approx(1.1, abs=0.03) for g in growth)
    assert sc.period_ratio(0.4, 0.5) == pytest.approx(1.1)


def test_errata3_small_eta1_makes_the_accelerations_grow():
    # (0.1, 0.5): rho1/eta2 = 0.65 < eta2^(1/3) = 0.79, predicted growth 1.35 per iteration
    e, w0 = 0.06, 0.03
    rows = iterate(math.pi / 4 - e, w0, math.pi / 4, 0.1, 0.5, 5)
    peaks = [r[2] for r in rows]
    growth = [peaks[k] / peaks[k - 1] for k in range(1, len(peaks))]
    assert sc.acceleration_ratio(0.1, 0.5) == pytest.approx(1.35, abs=0.01)
    assert all(g == pytest.approx(sc.acceleration_ratio(0.1, 0.5), abs=0.05) for g in growth)
    ok = iterate(math.pi / 4 - e, w0, math.pi / 4, 0.2, 0.5, 5)
    assert max(r[2] for r in ok) <= 1.02 * ok[0][2]    # (0.2, 0.5): bounded


@pytest.mark.parametrize("eta1, eta2, name, words", [
    (0.4, 0.5, "eta1", "T_k grow"), (0.1, 0.5, "eta1", "accelerations grow"),
    (0.2, 0.3, "eta2", "> 1/3"), (0.0, 0.5, "eta1", "(0, 1)"), (0.2, 1.0, "eta2", "(0, 1)")])
def test_errata3_validator_rejects_bad_rates_naming_the_parameter(eta1, eta2, name, words):
    problems = sc.check_contraction_rates(eta1, eta2)
    assert problems and problems[0].startswith(name) and words in problems[0]
    with pytest.raises(ValueError, match=name):
        sc.validate_contraction_rates(eta1, eta2)


@pytest.mark.parametrize("eta1, eta2", [(0.2, 0.5), (0.3, 0.5), (1 / 3, 0.5), (0.45, 0.6)])
def test_errata3_validator_accepts_rates_that_work(eta1, eta2):
    assert sc.check_contraction_rates(eta1, eta2) == []
    lo, hi = sc.eta1_bounds(eta2)
    assert lo <= eta1 <= hi + 1e-12


# --------------------------------------------------------------------------- ERRATA 4
def test_errata4_starting_on_a_region_boundary_reverses_the_passive_velocity():
    q2d, w, eta1, eta2 = math.pi / 4, 0.1, 0.2, 0.5
    assert sc.in_contraction_region(0.01, w, q2d)      # inside the paper's region, barely
    ratio, ratio_path = [], []
    starts = (0.01, 0.03, 0.1, 0.4 * q2d, 0.5 * q2d, 0.7 * q2d)
    for q2k in starts:
        T = sc.iteration_period(q2d, q2k, w, eta1)
        A = sc.contraction_amplitude(T, q2k, w, K2, eta2)
        ratio.append(one_iteration(q2k, w, T, A).y[3, -1] / w)
        # the law's default: sin 2q2 averaged along the coasting path instead of at q2k
        Ap = sc.contraction_amplitude(T, q2k, w, K2, eta2,
                                      sin2=sc.path_weighted_sin2(q2k, w, T))
        ratio_path.append(one_iteration(q2k, w, T, Ap).y[3, -1] / w)
    assert [r < 0.0 for r in ratio] == [True, True, True, False, False, False]
    assert ratio[0] < -10.0                            # violently reversed
    assert all(0.4 < r < 0.55 for r in ratio_path)      # never reversed, ~eta2
    # sin 2q2k -> 0 makes A_k blow up
    A = [abs(sc.contraction_amplitude(sc.iteration_period(q2d, x, w, eta1), x, w, K2, eta2))
         for x in (1e-2, 1e-4, 1e-6)]
    assert A[1] > 9 * A[0] and A[2] > 9 * A[1]


def test_errata4_outside_the_region_the_amplitude_is_refused():
    with pytest.raises(ValueError, match="outside a contraction region"):
        sc.contraction_amplitude(1.0, 2.0, 0.1, K2, 0.5)     # q2 in II with q2' > 0
    assert not sc.in_contraction_region(2.0, 0.1, 2.5)
    assert sc.in_contraction_region(2.0, -0.1, 1.8)


# --------------------------------------------------------------------------- ERRATA 5
def nominal_pfl(q2, w, a):
    """ERRATA's nominal PFL (b = 0), what a friction-free controller applies."""
    s, c = math.sin(q2), math.cos(q2)
    return (2.0 - (0.5 * s) ** 2 / 1.25) * a - 0.5 * c * w * w


def q1_drift_of_one_iteration(friction):
    q2k, w, q2d = 0.3, 0.15, math.pi / 4
    T = sc.iteration_period(q2d, q2k, w, 0.2)
    A = sc.contraction_amplitude(T, q2k, w, K2, 0.5)

    def rhs(t, x):
        tau = nominal_pfl(x[1], x[3], a_cmd(t, T, A))
        return pr_plant.rhs(t, x, tau, *friction)
    y = solve_ivp(rhs, (0, T), [0.0, q2k, 0.0, w], method="DOP853", rtol=1e-11, atol=1e-13,
                  max_step=T / 400).y[:, -1]
    return y[0], y[2]


def test_errata5_with_friction_q1_drifts_from_q1d_over_an_iteration():
    dq, dv = q1_drift_of_one_iteration((0.0, 0.0))
    assert abs(dq) < 1e-8 and abs(dv) < 1e-8           # PFL exact: q1 returns
    dq, dv = q1_drift_of_one_iteration((0.02, 0.02))
    assert 1e-4 < abs(dq) < 3e-3                         # "up to about 1e-3 m"
    assert abs(dv) > 1e-4                                # and q1' is not 0 either
