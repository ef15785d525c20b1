"""The closed-form model of the two-link arms under gravity (Pendubot, Acrobot and their
fully actuated parent; models/rr_model.py) against MuJoCo and against physics.

Truth: MuJoCo's own rigid-body algorithms on the MJCF built from the same robot file
(composite rigid body for M, recursive Newton-Euler for the bias), energy conservation of
the simulated arm, and the RealAI Gym leaderboard's parameters (inertias about the joint
axes) for the robot files.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uam_common.robot_spec import load_robot
from uam_control.models.closed_form import closed_form_model
from uam_control.models.rr_model import RRModel
from uam_sim.engine import SimEngine
from uam_sim.mujoco_model import MuJoCoModel

ROBOTS = ("pendubot", "acrobot", "rr_full")
RNG = np.random.default_rng(16)
STATES = [(RNG.uniform(-math.pi, math.pi, 2), RNG.uniform(-6.0, 6.0, 2)) for _ in range(20)]


@pytest.mark.parametrize("name", ROBOTS)
def test_the_robot_files_hold_the_leaderboard_model_with_its_inertias_about_the_axes(name):
    spec = load_robot(name)
    assert spec.structure == "rr"
    assert tuple(spec.gravity) == (9.81, 0.0)
    np.testing.assert_array_equal(spec.link_mass, [0.5234602302310271, 0.6255677234174437])
    np.testing.assert_array_equal(spec.link_length, [0.2, 0.3])
    np.testing.assert_array_equal(spec.link_com, [0.2, 0.25569305436052964])
    about_axes = spec.link_inertia + spec.link_mass * spec.link_com ** 2
    np.testing.assert_allclose(about_axes, [0.031887199591513114, 0.05086984812807257],
                               rtol=1e-15)
    actuated = {"pendubot": [True, False], "acrobot": [False, True], "rr_full": [True, True]}
    assert list(spec.actuated) == actuated[name]
    assert max(spec.effort_limit) == 6.0


@pytest.mark.parametrize("name", ROBOTS)
def test_inertia_and_bias_are_mujocos_at_random_states(name):
    spec = load_robot(name)
    model, truth = closed_form_model(spec), MuJoCoModel(spec)
    assert isinstance(model, RRModel)
    for q, qdot in STATES:
        np.testing.assert_allclose(model.inertia(q), truth.inertia(q), atol=1e-12)
        np.testing.assert_allclose(model.gravity_torque(q), truth.gravity(q), atol=1e-12)
        np.testing.assert_allclose(model.bias(q, qdot), truth.bias(q, qdot), atol=1e-11)
        M, c, g, ct = model.momentum_terms(q, qdot)
        M_, c_, g_, ct_ = truth.momentum_terms(q, qdot)
        np.testing.assert_allclose(c, c_, atol=1e-11)
        np.testing.assert_allclose(ct, ct_, atol=1e-9)


def test_hanging_at_rest_is_an_equilibrium_and_upright_another_the_robot_falls_from():
    model = closed_form_model(load_robot("pendubot"))
    for q in ((0.0, 0.0), (math.pi, 0.0)):
        np.testing.assert_allclose(model.gravity_torque(q), 0.0, atol=1e-15)
    # below the upright, gravity pulls link 1 further down (positive q1'' past pi)
    assert model.forward_dynamics((math.pi + 0.01, 0.0), (0.0, 0.0), (0.0, 0.0))[0] > 0.0
    # the potential energy is least hanging and greatest upright: 2 g (m1 r1 + m2 l1 + m2 r2)
    spec = load_robot("pendubot")
    rise = model.potential_energy((math.pi, 0.0)) - model.potential_energy((0.0, 0.0))
    m, r, l = spec.link_mass, spec.link_com, spec.link_length
    assert rise == pytest.approx(2 * 9.81 * (m[0] * r[0] + m[1] * (l[0] + r[1])), rel=1e-14)


@pytest.mark.parametrize("name", ("pendubot", "acrobot"))
def test_the_simulated_arm_left_alone_keeps_its_energy_for_10_s(name):
    # MuJoCo's RK4 at 1 ms, gravity on, no friction, no input: T + V of the closed form
    # must stay what it was (a sign error in G or a missing term would not).
    spec = load_robot(name)
    model = closed_form_model(spec)
    engine = SimEngine(spec, physics_dt=1e-3)
    engine.reset(q=np.array([2.0, -1.0]), qdot=np.array([0.5, 3.0]))
    rest = model.potential_energy((0.0, 0.0))         # hanging at rest: the least energy
    e0 = model.energy(engine.q, engine.qdot)
    worst = 0.0
    for _ in range(10):
        engine.step(1000)
        worst = max(worst, abs(model.energy(engine.q, engine.qdot) - e0))
    assert e0 - rest > 1.0 and worst < 1e-6 * (e0 - rest)


def test_in_the_simulator_hanging_is_at_rest_and_upright_falls():
    engine = SimEngine(load_robot("pendubot"), physics_dt=1e-3)
    engine.reset(q=np.zeros(2))
    engine.step(2000)
    assert np.abs(engine.q).max() < 1e-12 and np.abs(engine.qdot).max() < 1e-12
    engine.reset(q=np.array([math.pi - 1e-3, 0.0]))
    engine.step(2000)
    assert abs(engine.q[0] - math.pi) > 0.1       # unstable: it falls within 2 s
