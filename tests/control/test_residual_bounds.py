"""The residual a healthy robot shows stays within what ResidualBounds says, by two methods.

Model error: the plant is MuJoCo's model of a robot whose masses and inertias differ from
the believed ones by up to the configured uncertainty; the bound is the closed form's.
Noise: the momentum observer run on a free motion measured with Gaussian noise; its
residual's std is compared with the predicted one.
"""

from __future__ import annotations

import numpy as np
import pytest

from uam_common.robot_spec import load_robot
from uam_control.estimation.momentum_observer import MomentumObserver
from uam_control.faults.residual_bounds import ResidualBounds
from uam_control.models.closed_form import closed_form_model
from uam_sim.engine import SimEngine
from uam_sim.mujoco_model import MuJoCoModel

pytestmark = pytest.mark.timeout(120)

ROBOTS = ["pr_full", "xyrr_full", "pr", "xyrr"]


def bounds(spec, uncertainty=0.1, friction=0.0, noise=(0.0, 0.0), gain=50.0, refresh=1):
    """Every sample evaluated (refresh 1): the states of these tests jump."""
    return ResidualBounds(spec, closed_form_model, np.full(spec.n, gain), uncertainty,
                          uncertainty, np.full(spec.n, friction), *noise, refresh=refresh)


def inverse_dynamics(model, q, qdot, qdd):
    M, c, g, _ = model.momentum_terms(q, qdot)
    return M @ qdd + c + g


@pytest.mark.parametrize("name", ROBOTS)
def test_the_model_error_bound_covers_every_mass_and_inertia_within_the_uncertainty(name):
    spec = load_robot(name)
    rng = np.random.default_rng(7)
    bound_of = bounds(spec, 0.1)
    model = closed_form_model(spec)
    worst = 0.0
    for _ in range(30):
        true = spec.with_changes(
            link_mass=spec.link_mass * rng.uniform(0.9, 1.1, spec.n),
            link_inertia=spec.link_inertia * rng.uniform(0.9, 1.1, spec.n))
        plant = MuJoCoModel(true)              # a second method for the true robot
        q = rng.uniform(-2.0, 2.0, spec.n)
        qdot = rng.uniform(-3.0, 3.0, spec.n)
        qdd = rng.uniform(-20.0, 20.0, spec.n)
        tau = inverse_dynamics(model, q, qdot, qdd)  # the command that predicts qdd
        error = np.abs(inverse_dynamics(plant, q, qdot, qdd) - tau)
        bound = bound_of.model_error(q, qdot, tau)
        assert np.all(error <= bound + 1e-6), (error, bound)
        worst = max(worst, float(np.max(error / np.maximum(bound, 1e-9))))
    # and not vacuous: some draw uses at least a third of it
    assert worst > 0.3, worst


def test_the_effort_of_a_parameter_is_linear_so_a_doubled_parameter_measures_it():
    spec = load_robot("xyrr_full")
    rng = np.random.default_rng(3)
    q, qdot, qdd = (rng.uniform(-2, 2, 4) for _ in range(3))
    for field in ("link_mass", "link_inertia"):
        for link in range(spec.n):
            def tau(factor):
                values = np.array(getattr(spec, field), dtype=float)
                values[link] *= factor
                return inverse_dynamics(closed_form_model(spec.with_changes(**{field: values})),
                                        q, qdot, qdd)
            np.testing.assert_allclose(tau(3.0) - tau(2.0), tau(2.0) - tau(1.0), atol=1e-9)


def test_friction_uncertainty_adds_its_share_of_the_velocity():
    spec = load_robot("pr_full")
    q, qdot, tau = np.zeros(2), np.array([2.0, -1.0]), np.zeros(2)
    with_friction = bounds(spec, 0.0, friction=0.05).model_error(q, qdot, tau)
    np.testing.assert_allclose(with_friction, [0.1, 0.05])


@pytest.mark.parametrize("name", ["pr_full", "xyrr_full"])
@pytest.mark.parametrize("noise", [(0.0, 1e-4), (1e-3, 0.0), (1e-4, 1e-4)],
                         ids=["velocity", "position", "both"])
def test_the_residual_noise_std_is_predicted_within_15_percent(name, noise):
    spec = load_robot(name)
    engine = SimEngine(spec)
    engine.reset(np.zeros(spec.n) + 0.3, np.linspace(1.0, 2.0, spec.n))  # free motion
    model = closed_form_model(spec)
    observer = MomentumObserver(model)
    bound_of = bounds(spec, noise=noise)
    rng = np.random.default_rng(11)
    residuals, predicted = [], []
    for k in range(3000):
        q = engine.q + noise[0] * rng.standard_normal(spec.n)
        qdot = engine.qdot + noise[1] * rng.standard_normal(spec.n)
        residuals.append(observer.update(engine.time, q, qdot, np.zeros(spec.n)))
        predicted.append(bound_of.noise_std(engine.q, engine.qdot, engine.physics_dt))
        engine.step()
    measured = np.std(np.array(residuals)[200:], axis=0)
    # (the std varies along the motion: compare the pooled variances)
    expected = np.sqrt(np.mean(np.array(predicted)[200:] ** 2, axis=0))
    np.testing.assert_allclose(measured, expected, rtol=0.15)
