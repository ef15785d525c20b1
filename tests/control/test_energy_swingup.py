"""Energy-based swing-up of the Pendubot and the Acrobot (laws/gravity/energy_swingup.py).

Truth: the leaderboard's simulation (RK4 at 2 ms, torque held and clipped) of the closed-form
model (itself tested against MuJoCo in test_rr_model.py); the end-effector height and the
upright computed here from the samples; the energy from ``model.energy``, whose change over
a step of held torque must equal the work ``tau_a * delta q_a`` of the one motor (the arm
is frictionless); the acceleration the effort produces from ``model.forward_dynamics``.
The catch is a test-local switch to ``LQRBalance`` (and it stays there) once the error
from the upright is inside an LQR level set ``dx^T P dx < rho`` (P: Riccati solution of
the same Q, R; rho checked by simulation to be inside the clipped LQR's basin along
swing-up approaches).
"""

from __future__ import annotations

import math
from dataclasses import FrozenInstanceError

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from uam_common.robot_spec import load_robot
from uam_control.laws.gravity.energy_swingup import EnergySwingUp, EnergySwingUpGains
from uam_control.laws.gravity.lqr_balance import LQRBalance, upright_linearization
from uam_control.models.closed_form import closed_form_model
from uam_control.models.rr_rollout import LEADERBOARD_DT, rollout
from uam_experiments.leaderboard_score import criteria

LIMIT = 6.0                     # N m, the leaderboard's motor limit
L1, L2 = 0.2, 0.3               # m, the link lengths of config/robots/*.yaml
T_FINAL = 10.0                  # s, the leaderboard's run
#: robot -> (driven joint, LQR Q, LQR R, catch level rho).
CATCH = {"pendubot": (0, (0.00125, 0.65, 0.000688, 0.000936), 25.0, 10.0),
         "acrobot": (1, (10.0, 10.0, 1.0, 1.0), 100.0, 23.0)}


class CatchSwitch:
    """Swing-up until ``dx^T P dx < rho``, then the LQR balance for good."""

    def __init__(self, model, actuated, Q, R, rho):
        self.swingup = EnergySwingUp(model, actuated, LIMIT)
        self.lqr = LQRBalance(model, actuated, LIMIT, Q, R)
        A, B = upright_linearization(model, actuated)
        self.P = solve_continuous_are(A, B, np.diag(Q), np.array([[R]]))
        self.rho = rho
        self.t_catch = None

    def update(self, time, q, qdot):
        if self.t_catch is None:
            dx = self.lqr.error(q, qdot)
            if dx @ self.P @ dx < self.rho:
                self.t_catch = time
        law = self.swingup if self.t_catch is None else self.lqr
        return law.update(time, q, qdot)


def run(name, x0):
    actuated, Q, R, rho = CATCH[name]
    model = closed_form_model(load_robot(name))
    switch = CatchSwitch(model, actuated, Q, R, rho)
    limits = [0.0, 0.0]
    limits[actuated] = LIMIT
    result = rollout(model, switch, np.asarray(x0, dtype=float), T_FINAL, effort_limit=limits)
    return model, switch, result


def wrapped(angle):
    return (np.asarray(angle) + math.pi) % (2.0 * math.pi) - math.pi


def assert_caught_upright(name, switch, r):
    actuated = CATCH[name][0]
    assert switch.t_catch is not None, f"{name}: never got near the upright"
    # The tip stays above 0.9 (l1 + l2) for the final second, computed from the samples.
    y = -L1 * np.cos(r.X[:, 0]) - L2 * np.cos(r.X[:, 0] + r.X[:, 1])
    assert np.all(y[r.T >= T_FINAL - 1.0] > 0.45)
    final = np.array([wrapped(r.X[-1, 0] - math.pi), wrapped(r.X[-1, 1]), r.X[-1, 2],
                      r.X[-1, 3]])
    assert np.abs(final).max() < 1e-2
    assert np.abs(r.U[:, actuated]).max() <= LIMIT
    assert np.all(r.U[:, 1 - actuated] == 0.0)
    assert criteria(r.T, r.X, r.U, L1, L2)["success"]
    # Once caught, the balance holds it: the phase never returns to the swing-up.
    k = int(round(switch.t_catch / LEADERBOARD_DT))
    assert set(r.phases[:k]) == {"swingup"} and set(r.phases[k:]) == {"balance"}


@pytest.fixture(scope="module")
def from_rest():
    """The 10 s leaderboard run of each robot from the exact hanging rest."""
    return {name: run(name, np.zeros(4)) for name in CATCH}


@pytest.mark.parametrize("name", CATCH)
def test_swings_up_from_hanging_rest_and_the_lqr_keeps_it_upright(from_rest, name):
    _, switch, r = from_rest[name]
    assert_caught_upright(name, switch, r)
    assert switch.t_catch < 4.0       # about 2.3 s (Pendubot) and 1.0 s (Acrobot)


@pytest.mark.parametrize("name", CATCH)
def test_energy_rate_equals_the_motor_power_along_the_run(from_rest, name):
    # (1) of the module: with the torque held over a step, Delta E = tau_a Delta q_a.
    model, _, r = from_rest[name]
    actuated = CATCH[name][0]
    E = np.array([model.energy(x[:2], x[2:]) for x in r.X])
    work = r.U[:-1, actuated] * np.diff(r.X[:, actuated])
    assert np.abs(np.diff(E)).max() > 0.05                 # energy does flow
    np.testing.assert_allclose(np.diff(E), work, atol=1e-6)


@pytest.mark.parametrize("name", CATCH)
def test_the_swingup_brings_the_energy_to_the_upright_energy(from_rest, name):
    model, switch, r = from_rest[name]
    law = switch.swingup
    assert switch.t_catch is not None
    k = int(round(switch.t_catch / LEADERBOARD_DT))
    e_tilde = np.array([law.energy_error(x[:2], x[2:]) for x in r.X[:k + 1]])
    upright = model.potential_energy([math.pi, 0.0])
    np.testing.assert_allclose(e_tilde[0], model.potential_energy([0.0, 0.0]) - upright)
    assert abs(e_tilde[0]) > 7.0                           # J: from the bottom ...
    # ... to within 10 % of it over the last quarter of the swing-up, 5 % at the catch.
    assert np.abs(e_tilde[3 * k // 4:]).max() < 0.1 * abs(e_tilde[0])
    assert abs(e_tilde[-1]) < 0.05 * abs(e_tilde[0])


def test_the_pendubot_lyapunov_function_does_not_increase_while_pfl_is_exact(from_rest):
    # W' = -k_V q1'^2 <= 0 wherever the effort is not clipped (module docstring (3)-(4));
    # over a 2 ms step of held torque the increase can only be a discretization residue.
    _, switch, r = from_rest["pendubot"]
    law = switch.swingup
    assert law.gains.law == "lyapunov" and switch.t_catch is not None
    k = int(round(switch.t_catch / LEADERBOARD_DT))
    W = np.array([law.lyapunov_function(x[:2], x[2:]) for x in r.X[:k + 1]])
    exact = np.array([not (o.extras["clipped"] or o.extras["kick"])
                      for o in (law.update(0.0, x[:2], x[2:]) for x in r.X[:k])])
    assert exact.sum() > 0.5 * k
    assert np.diff(W)[exact].max() < 1e-4                  # J^2, with W(0) about 11 J^2
    assert W[-1] < 0.05 * W[0]


@pytest.mark.parametrize("name", CATCH)
@pytest.mark.parametrize("x0", [(0.0, 0.0, 0.3, 0.0), (0.5, 0.0, 0.0, 0.0),
                                (0.0, 0.0, 0.0, -0.3)])
def test_other_starts_are_swung_up_and_caught_within_the_run(name, x0):
    _, switch, r = run(name, x0)
    assert_caught_upright(name, switch, r)


@pytest.mark.parametrize("name", CATCH)
def test_effort_is_zero_on_the_passive_joint_within_the_limit_and_realises_the_pfl(name):
    actuated = CATCH[name][0]
    model = closed_form_model(load_robot(name))
    law = EnergySwingUp(model, actuated, LIMIT)
    rng = np.random.default_rng(3)
    realised = 0
    for _ in range(400):
        q = rng.uniform(-math.pi, math.pi, 2)
        qdot = rng.uniform(-8.0, 8.0, 2)
        out = law.update(0.0, q, qdot)
        assert out.effort.shape == (2,) and out.acceleration.shape == (1,)
        assert out.effort[1 - actuated] == 0.0
        assert abs(out.effort[actuated]) <= LIMIT
        assert out.phase == "swingup" and not out.done
        assert out.reference_position[actuated] == law.target_angle
        assert np.isnan(out.reference_position[1 - actuated])
        again = law.update(5.0, q.copy(), qdot.copy())    # deterministic, time-free
        np.testing.assert_array_equal(again.effort, out.effort)
        if not out.extras["clipped"]:
            realised += 1
            qdd = model.forward_dynamics(q, qdot, out.effort)
            assert qdd[actuated] == pytest.approx(out.acceleration[0], rel=1e-9, abs=1e-9)
    assert realised > 20


@pytest.mark.parametrize("name", CATCH)
def test_the_hanging_rest_gets_a_kick_and_bad_states_get_zero_effort(name):
    actuated = CATCH[name][0]
    law = EnergySwingUp(closed_form_model(load_robot(name)), actuated, LIMIT)
    out = law.update(0.0, np.zeros(2), np.zeros(2))
    assert out.extras["kick"] and "kick" in out.note
    assert out.acceleration[0] == law.gains.kick_acceleration
    assert out.effort[actuated] != 0.0 and out.effort[1 - actuated] == 0.0
    for q, qdot in (([math.nan, 0.0], [0.0, 0.0]), ([0.0, 0.0], [0.0, math.inf])):
        bad = law.update(0.0, q, qdot)
        np.testing.assert_array_equal(bad.effort, np.zeros(2))
        assert "non-finite" in bad.note


def test_gains_are_frozen_checked_and_the_lyapunov_denominator_is_guarded():
    gains = EnergySwingUpGains.for_robot(0)
    assert gains.law == "lyapunov" and EnergySwingUpGains.for_robot(1).law == "spong"
    with pytest.raises(FrozenInstanceError):
        gains.lyapunov_kd = 1.0
    for bad in ({"law": "bang-bang"}, {"energy_band": 0.0}, {"kick_acceleration": 0.0},
                {"pump_gain": math.nan}, {"pd_kp": -1.0}):
        with pytest.raises(ValueError):
            EnergySwingUpGains(**bad)
    with pytest.raises(ValueError):
        EnergySwingUpGains.for_robot(2)
    model = closed_form_model(load_robot("pendubot"))
    law = EnergySwingUp(model, 0, LIMIT)
    # k_D must exceed E_b max M_bar, M_bar = M11 - M12^2 / M22, largest at q2 = pi/2.
    M = model.inertia([0.0, math.pi / 2])
    bound = gains.energy_band * (M[0, 0] - M[0, 1] ** 2 / M[1, 1])
    assert law.max_reduced_inertia * gains.energy_band == pytest.approx(bound, rel=1e-6)
    with pytest.raises(ValueError):
        EnergySwingUp(model, 0, LIMIT, EnergySwingUpGains(lyapunov_kd=0.99 * bound))
    with pytest.raises(ValueError):
        EnergySwingUp(model, 0, 0.0)
