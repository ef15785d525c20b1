"""Generalized-momentum residual (De Luca and Mattone), sampled at 1 kHz.

Independent truth: the MuJoCo simulator (SimEngine, efforts held over each
1 ms step) with and without an injected actuator fault, and the discrete
solution of the filter r' = K (tau_f - r) for a held tau_f:
r_k = a r_{k-1} + (1 - a) tau_f,k with a = exp(-K dt).
"""

from __future__ import annotations

import numpy as np
import pytest

from uam_sim.mujoco_model import MuJoCoModel
from uam_control.estimation.momentum_observer import DEFAULT_GAIN, MomentumObserver
from uam_sim.engine import SimEngine
from uam_common.robot_spec import load_robot

pytestmark = pytest.mark.timeout(60)


def effort_profile(n, t):
    """A nontrivial open-loop effort: several sines per joint (N, N m)."""
    amp = np.array([6.0, 3.0, 1.5, 0.6])[:n]
    f1 = np.array([0.7, 1.3, 0.9, 1.7])[:n]
    f2 = np.array([2.3, 0.4, 3.1, 1.1])[:n]
    return amp * (np.sin(2 * np.pi * f1 * t + np.arange(n))
                  + 0.5 * np.sin(2 * np.pi * f2 * t))


def simulate(name, duration, fault=None, noise=(0.0, 0.0), gain=DEFAULT_GAIN, every=1,
             seed=0):
    """Drive the robot open loop; feed the observer every `every` physics steps.

    Returns times, residuals, held commands and applied efforts (per sample).
    """
    spec = load_robot(name)
    n = spec.n
    engine = SimEngine(spec)
    engine.reset(np.full(n, 0.1), np.zeros(n))
    if fault is not None:
        engine.inject_fault(*fault)
    rng = np.random.default_rng(seed)
    sigma_q, sigma_v = noise

    def measured():
        return (engine.q + sigma_q * rng.standard_normal(n),
                engine.qdot + sigma_v * rng.standard_normal(n))

    obs = MomentumObserver(MuJoCoModel(spec), gain=gain)
    q, v = measured()
    obs.update(engine.time, q, v, np.zeros(n))
    out_t, out_r, out_u, out_a = [], [], [], []
    for _ in range(int(round(duration / (every * engine.physics_dt)))):
        u = np.clip(effort_profile(n, engine.time), -spec.effort_limit, spec.effort_limit)
        engine.set_command(u)
        applied = engine.applied_effort  # held over the step(s) that start now
        engine.step(every)
        q, v = measured()
        out_r.append(obs.update(engine.time, q, v, u))
        out_t.append(engine.time)
        out_u.append(u)
        out_a.append(applied)
    return (np.array(out_t), np.array(out_r), np.array(out_u), np.array(out_a), obs)


@pytest.mark.parametrize("name", ["pr_full", "xyrr_full", "pr", "xyrr"])
def test_residual_stays_tiny_without_fault(name):
    t, r, u, _, _ = simulate(name, 5.0)
    worst = np.abs(r).max()
    print(f"\n{name}: max |r| without fault over 5 s at 1 kHz = {worst:.2e} "
          f"(max |tau| = {np.abs(u).max():.1f})")
    assert worst < 1e-5  # brief: < 1e-3 N; measured ~1e-6


def test_residual_is_tiny_at_a_slower_sampling_rate_too():
    # 500 Hz samples, each command held over 2 physics steps: same design, dt = 2 ms.
    _, r, _, _, _ = simulate("xyrr_full", 3.0, every=2)
    assert np.abs(r).max() < 1e-4


def test_torque_loss_on_q2_residual_is_the_first_order_filter_of_the_lost_torque():
    t, r, u, applied, obs = simulate("pr_full", 2.0, fault=("q2", "torque_loss", 0.0, 1.0))
    tau_f = applied - u                      # = -tau_cmd2 on q2 from t = 1 s, else 0
    onset = np.searchsorted(t, 1.0 + 1e-9)   # first sample after the first faulty step
    assert np.all(tau_f[:onset, 1] == 0.0) and np.all(tau_f[onset:, 1] == -u[onset:, 1])
    a = float(np.exp(-DEFAULT_GAIN * 1e-3))
    expected = np.zeros_like(r)
    for k in range(1, len(t)):
        expected[k] = a * expected[k - 1] + (1.0 - a) * tau_f[k]
    err = np.abs(r - expected).max(axis=0)
    print(f"\nr vs discrete filter of tau_f: max error {err} (|r2| up to "
          f"{np.abs(r[:, 1]).max():.2f} N m)")
    assert err[1] < 1e-5
    assert np.abs(r[:, 0]).max() < 1e-5  # isolation by structure: r1 does not see it


def test_constant_command_loss_gives_the_continuous_step_response():
    # Held command (2, 1.5); q2 loses its torque at 0.5 s: r2 = -1.5 (1 - exp(-K (t - 0.5))).
    spec = load_robot("pr_full")
    engine = SimEngine(spec)
    engine.reset([0.0, 0.3], [0.2, -0.5])
    engine.inject_fault("q2", "torque_loss", at_time=0.5)
    obs = MomentumObserver(MuJoCoModel(spec))
    obs.update(engine.time, engine.q, engine.qdot, np.zeros(2))
    u = np.array([2.0, 1.5])
    engine.set_command(u)
    worst = 0.0
    for _ in range(800):
        engine.step()
        r = obs.update(engine.time, engine.q, engine.qdot, u)
        t = engine.time
        step = -1.5 * (1.0 - np.exp(-DEFAULT_GAIN * (t - 0.5))) if t > 0.5 else 0.0
        worst = max(worst, abs(r[1] - step), abs(r[0]))
    assert worst < 1e-5
    assert r[1] == pytest.approx(-1.5 * (1.0 - np.exp(-DEFAULT_GAIN * 0.3)), abs=1e-5)


def test_xyrr_losing_q3_shows_on_r3_only():
    t, r, u, applied, _ = simulate("xyrr_full", 1.5, fault=("q3", "torque_loss", 0.0, 1.0))
    a = float(np.exp(-DEFAULT_GAIN * 1e-3))
    expected = np.zeros(len(t))
    for k in range(1, len(t)):
        expected[k] = a * expected[k - 1] + (1.0 - a) * (applied[k, 2] - u[k, 2])
    assert np.abs(r[:, 2] - expected).max() < 1e-5
    assert np.abs(r[:, [0, 1, 3]]).max() < 1e-5
    assert np.abs(expected).max() > 0.5


def test_measurement_noise_gives_a_bounded_residual_noise_level():
    sigma_q, sigma_v = 1e-4, 1e-3
    spec = load_robot("pr_full")
    t, r, _, _, obs = simulate("pr_full", 5.0, noise=(sigma_q, sigma_v))
    std = r.std(axis=0)
    peak = np.abs(r).max(axis=0)
    # Prediction: r reacts to momentum noise with gain ~K: std ~ K M_ii sigma_v
    # (position noise only enters through M(q) and C^T qdot, far smaller).
    m_diag = np.diag(MuJoCoModel(spec).inertia(np.array([0.0, 0.0])))
    predicted = DEFAULT_GAIN * np.abs(m_diag) * sigma_v
    print(f"\nnoise sigma_q={sigma_q}, sigma_v={sigma_v}, K={DEFAULT_GAIN}: residual std "
          f"{std.round(4)} (predicted ~{predicted.round(4)}), peak {peak.round(3)}")
    assert np.all(std < 1.5 * predicted) and np.all(std > 0.5 * predicted)
    assert np.all(peak < 6.0 * predicted)
    # Position noise alone is negligible by comparison.
    _, r_q, _, _, _ = simulate("pr_full", 2.0, noise=(sigma_q, 0.0))
    print(f"position noise alone: residual std {r_q.std(axis=0)}")
    assert np.all(r_q.std(axis=0) < 0.1 * predicted)


def test_gain_sets_the_filter_time_constant():
    for gain in (20.0, 100.0):
        t, r, u, applied, _ = simulate("pr_full", 1.2, fault=("q2", "torque_loss", 0.0, 1.0),
                                       gain=gain)
        a = float(np.exp(-gain * 1e-3))
        expected = np.zeros(len(t))
        for k in range(1, len(t)):
            expected[k] = a * expected[k - 1] + (1.0 - a) * (applied[k, 1] - u[k, 1])
        assert np.abs(r[:, 1] - expected).max() < 1e-5


def test_first_sample_initialises_and_bad_input_names_the_field():
    spec = load_robot("pr_full")
    obs = MomentumObserver(MuJoCoModel(spec), gain=[40.0, 60.0])
    assert not obs.initialized
    q, v = np.array([0.1, 0.2]), np.array([0.3, -0.4])
    np.testing.assert_array_equal(obs.update(0.0, q, v, [99.0, 99.0]), [0.0, 0.0])
    assert obs.initialized and obs.time == 0.0
    np.testing.assert_allclose(obs.momentum, MuJoCoModel(spec).inertia(q) @ v)
    with pytest.raises(ValueError, match="^t:"):
        obs.update(0.0, q, v, [0.0, 0.0])
    with pytest.raises(ValueError, match="^q:"):
        obs.update(0.001, [0.0], v, [0.0, 0.0])
    with pytest.raises(ValueError, match="^tau:"):
        obs.update(0.001, q, v, [float("nan"), 0.0])
    assert obs.time == 0.0  # unchanged by the rejected samples
    with pytest.raises(ValueError, match="^gain"):
        MomentumObserver(MuJoCoModel(spec), gain=0.0)
    obs.reset(1.0, q, v)
    assert obs.time == 1.0 and np.all(obs.residual == 0.0)


def test_quadratic_rule_keeps_the_residual_small_at_high_speed():
    # Full effort on both joints for 0.3 s: q1' reaches ~15 m/s, q2' ~12 rad/s.
    spec = load_robot("pr_full")
    engine = SimEngine(spec)
    model = MuJoCoModel(spec)
    quad, trap = MomentumObserver(model), MomentumObserver(model, quadratic=False)
    for obs in (quad, trap):
        obs.update(0.0, engine.q, engine.qdot, np.zeros(2))
    u = spec.effort_limit * np.array([1.0, -1.0])
    engine.set_command(u)
    worst_q = worst_t = 0.0
    for _ in range(300):
        engine.step()
        worst_q = max(worst_q, np.abs(quad.update(engine.time, engine.q, engine.qdot, u)).max())
        worst_t = max(worst_t, np.abs(trap.update(engine.time, engine.q, engine.qdot, u)).max())
    print(f"\nhigh speed (|qdot| = {np.abs(engine.qdot).round(1)}): max |r| quadratic "
          f"{worst_q:.1e}, trapezoidal {worst_t:.1e}")
    assert worst_q < 1e-4 and worst_q < 0.05 * worst_t
