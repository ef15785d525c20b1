"""The generic planar-chain model against MuJoCo, a numerical Lagrangian, the hand-derived
models of the paper's robots, and conservation of energy."""

from __future__ import annotations

import glob
import os

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from uam_common.robot_spec import RobotSpec, load_robot
from uam_control.models.closed_form import closed_form_model
from uam_control.models.planar_chain import PlanarChainModel
from uam_control.models.pr_model import PRModel
from uam_control.models.rr_model import RRModel
from uam_control.models.xyrr_model import XYRRModel
from uam_sim.mujoco_model import MuJoCoModel

from conftest import CONFIG

ROBOT_FILES = sorted(glob.glob(str(CONFIG / "robots" / "*.yaml")))
RNG = np.random.default_rng(2026)


def random_chain(joint_types, gravity=True) -> RobotSpec:
    """A chain of the given joints with random physical parameters."""
    n = len(joint_types)
    return RobotSpec(
        name="random", joint_names=tuple(f"j{i}" for i in range(n)),
        joint_types=tuple(joint_types), actuated=np.ones(n, dtype=bool),
        link_mass=RNG.uniform(0.5, 2.0, n), link_com=RNG.uniform(0.1, 0.6, n),
        link_inertia=RNG.uniform(0.01, 0.3, n), link_length=RNG.uniform(0.2, 1.0, n),
        effort_limit=np.ones(n), position_min=np.full(n, -1e9), position_max=np.full(n, 1e9),
        viscous_friction=RNG.uniform(0.0, 0.3, n),
        gravity=RNG.normal(size=2) * 5.0 if gravity else np.zeros(2))


RANDOM_CHAINS = [("hinge", "slide_x"), ("hinge", "slide_y", "hinge"),
                 ("slide_x", "slide_y", "hinge", "hinge", "hinge"),
                 ("slide_y", "hinge", "slide_x", "hinge"), ("hinge", "hinge", "hinge")]


def specs():
    for path in ROBOT_FILES:
        yield os.path.basename(path)[:-5], load_robot(path)
    for types in RANDOM_CHAINS:
        yield "random_" + "_".join(types), random_chain(types)


SPECS = list(specs())


@pytest.mark.parametrize("name,spec", SPECS, ids=[s[0] for s in SPECS])
def test_inertia_and_bias_equal_mujocos_at_random_states(name, spec):
    model = PlanarChainModel.from_spec(spec)
    truth = MuJoCoModel(spec, friction=spec.viscous_friction)   # the simulator's model
    for _ in range(5):
        q, qdot = RNG.normal(size=spec.n), RNG.normal(size=spec.n)
        scale = 1.0 + np.abs(truth.inertia(q)).max()
        assert np.abs(model.inertia(q) - truth.inertia(q)).max() < 1e-13 * scale
        assert np.abs(model.bias(q, qdot) - truth.bias(q, qdot)).max() < 1e-12 * scale
        assert np.abs(model.gravity_torque(q) - truth.gravity(q)).max() < 1e-12 * scale


@pytest.mark.parametrize("name,spec", SPECS, ids=[s[0] for s in SPECS])
def test_terms_equal_the_numerical_lagrangian(name, spec):
    """dT/dq and dV/dq by central differences of the energies, and the Euler-Lagrange
    bias d/dt(dT/dq') - dT/dq + dV/dq at q'' = 0 by differences along the motion."""
    model = PlanarChainModel.from_spec(spec)
    h = 1e-6
    eye = np.eye(spec.n)
    for _ in range(3):
        q, qdot = RNG.normal(size=spec.n), RNG.normal(size=spec.n)
        M, c_qdot, g, dt_dq = model.momentum_terms(q, qdot)
        numeric_dt = np.array([(model.kinetic_energy(q + h * e, qdot)
                                - model.kinetic_energy(q - h * e, qdot)) / (2 * h) for e in eye])
        numeric_dv = np.array([(model.potential_energy(q + h * e)
                                - model.potential_energy(q - h * e)) / (2 * h) for e in eye])
        assert np.abs(dt_dq - numeric_dt).max() < 1e-7
        assert np.abs(g - numeric_dv).max() < 1e-7
        # d/dt (M q') at q'' = 0 is (dM/dt) q': M along q(t) = q + t q'
        mdot_qdot = (model.inertia(q + h * qdot) - model.inertia(q - h * qdot)) @ qdot / (2 * h)
        assert np.abs(c_qdot - (mdot_qdot - dt_dq)).max() < 1e-7
        np.testing.assert_allclose(M, M.T, atol=1e-15)
        assert np.linalg.eigvalsh(M).min() > 0.0


@pytest.mark.parametrize("name", ["pr", "xyrr", "pendubot", "acrobot", "rr_full",
                                  "rr_horizontal"])
def test_the_hand_derived_models_are_special_cases(name):
    spec = load_robot(name)
    hand = {"pr": PRModel, "xyrr": XYRRModel}.get(spec.structure, RRModel).from_spec(spec)
    model = PlanarChainModel.from_spec(spec)
    for _ in range(5):
        q, qdot = RNG.normal(size=spec.n), RNG.normal(size=spec.n)
        np.testing.assert_allclose(model.inertia(q), hand.inertia(q), atol=1e-14)
        np.testing.assert_allclose(model.bias(q, qdot), hand.bias(q, qdot), atol=1e-13)
        for mine, theirs in zip(model.momentum_terms(q, qdot), hand.momentum_terms(q, qdot)):
            np.testing.assert_allclose(mine, theirs, atol=1e-13)


def test_closed_form_model_is_the_generic_one_for_new_chains_and_vertical_paper_robots():
    assert isinstance(closed_form_model(load_robot("xyrrr")), PlanarChainModel)
    assert isinstance(closed_form_model(load_robot("xyr")), PlanarChainModel)
    # the paper's XYRR model is horizontal: under gravity the generic one is used
    assert isinstance(closed_form_model(load_robot("xyrr_vertical")), PlanarChainModel)
    assert isinstance(closed_form_model(load_robot("xyrr")), XYRRModel)
    with pytest.raises(ValueError, match="gravity"):
        XYRRModel.from_spec(load_robot("xyrr_vertical"))


@pytest.mark.parametrize("types", RANDOM_CHAINS)
def test_energy_is_conserved_in_free_motion_without_friction(types):
    spec = random_chain(types).with_changes(viscous_friction=np.zeros(len(types)))
    model = PlanarChainModel.from_spec(spec)
    n = spec.n
    x0 = np.r_[RNG.normal(size=n), RNG.normal(size=n)]
    run = solve_ivp(lambda t, x: np.r_[x[n:], model.forward_dynamics(x[:n], x[n:], np.zeros(n))],
                    (0.0, 2.0), x0, rtol=1e-11, atol=1e-12)
    energies = [model.energy(x[:n], x[n:]) for x in run.y.T]
    assert np.ptp(energies) < 1e-8 * (1.0 + abs(energies[0]))


def test_a_slide_after_a_hinge_moves_along_the_link():
    spec = load_robot("xyr").with_changes(joint_types=("hinge", "slide_x", "hinge"))
    model = PlanarChainModel.from_spec(spec)
    q = np.array([0.3, 0.7, 0.0])   # link 0 at 0.3 rad, the slide 0.7 m along it
    origins = model.kinematics(q).origins
    assert np.allclose(origins[1], 0.7 * np.array([np.cos(0.3), np.sin(0.3)]), atol=1e-15)


def test_bad_shapes_are_rejected_naming_the_field():
    with pytest.raises(ValueError, match="^link_mass"):
        PlanarChainModel(("hinge",), [1.0, 2.0], [0.5], [0.1], [1.0])
    with pytest.raises(ValueError, match="^gravity"):
        PlanarChainModel(("hinge",), [1.0], [0.5], [0.1], [1.0], gravity=[9.81])
    with pytest.raises(ValueError, match="^joint_types"):
        PlanarChainModel(("ball",), [1.0], [0.5], [0.1], [1.0])
