"""SimEngine integrates the closed-form model accurately over 10 s at 1 kHz.

The reference is scipy's DOP853 (rtol = atol = 1e-12) on the closed-form
model written here (independent of MuJoCo), driven by the same input: a smooth
force profile sampled at the start of each 1 ms step and held over it, so the
reference is integrated step by step. Energy: without input and friction the
kinetic energy is conserved; with friction it decreases at every step.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from uam_sim.engine import SimEngine
from uam_common.robot_spec import load_robot

pytestmark = pytest.mark.timeout(60)

DT = 1e-3
DURATION = 10.0
STEPS = int(round(DURATION / DT))


# Closed-form models in the simulator's joint coordinates (see test_sim_dynamics).
def pr_model(spec):
    m1, m2 = spec.link_mass
    d2 = spec.link_com[1]
    j2 = spec.link_inertia[1] + m2 * d2 * d2

    def mass_bias(q, qd):
        s2, c2 = math.sin(q[1]), math.cos(q[1])
        B = np.array([[m1 + m2, -m2 * d2 * s2], [-m2 * d2 * s2, j2]])
        return B, np.array([-m2 * d2 * c2 * qd[1] ** 2, 0.0])
    return mass_bias


def xyrr_model(spec):
    mx, my, m3, m4 = spec.link_mass
    d3, d4 = spec.link_com[2], spec.link_com[3]
    i3, i4 = spec.link_inertia[2], spec.link_inertia[3]
    l3 = spec.link_length[2]
    a3, a4, h = m3 * d3 + m4 * l3, m4 * d4, m4 * l3 * d4
    b33, b44 = i3 + m3 * d3 ** 2 + m4 * l3 ** 2, i4 + m4 * d4 ** 2
    T = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]], float)

    def mass_bias(q, qd):
        th3, th4 = q[2], q[2] + q[3]
        w3, w4 = qd[2], qd[2] + qd[3]
        s3, c3, s4, c4 = math.sin(th3), math.cos(th3), math.sin(th4), math.cos(th4)
        s34, c34 = math.sin(th3 - th4), math.cos(th3 - th4)
        B = np.array([[mx + my + m3 + m4, 0.0, -a3 * s3, -a4 * s4],
                      [0.0, my + m3 + m4, a3 * c3, a4 * c4],
                      [-a3 * s3, a3 * c3, b33, h * c34],
                      [-a4 * s4, a4 * c4, h * c34, b44]])
        c = np.array([-a3 * c3 * w3 ** 2 - a4 * c4 * w4 ** 2,
                      -a3 * s3 * w3 ** 2 - a4 * s4 * w4 ** 2,
                      h * s34 * w4 ** 2, -h * s34 * w3 ** 2])
        return T.T @ B @ T, T.T @ c
    return mass_bias


MODELS = {"pr": pr_model, "xyrr": xyrr_model}


def kinetic_energy(mass_bias, q, qd):
    B, _ = mass_bias(q, qd)
    return 0.5 * qd @ B @ qd


def force_profile(name):
    """Smooth efforts (n,) at time t, N (0 on the passive joints)."""
    if name == "pr":
        return lambda t: np.array([2.0 * math.cos(1.1 * t) + math.sin(2.3 * t + 0.4), 0.0])
    return lambda t: np.array([3.0 * math.sin(0.9 * t) + 0.5 * math.cos(3.1 * t),
                               2.0 * math.cos(1.3 * t) - 1.0 * math.sin(0.4 * t), 0.0, 0.0])


def start_state(name):
    if name == "pr":
        return np.array([0.3, 0.4]), np.array([0.2, -1.2])
    return np.array([1.0, 1.0, 0.0, math.pi / 8]), np.array([0.1, -0.1, 0.8, -0.5])


def zero_momentum(mass_bias, q, qd, n_act):
    """Base velocities making the total linear momentum zero (no drift to a limit)."""
    B, _ = mass_bias(q, qd)
    qd = qd.copy()
    qd[:n_act] = np.linalg.solve(B[:n_act, :n_act], -B[:n_act, n_act:] @ qd[n_act:])
    return qd


def reference_run(mass_bias, b, q0, qd0, profile):
    """DOP853 step by step with the held input; returns q at every step (STEPS+1, n)."""
    n = len(q0)

    def rhs(t, y, tau):
        q, qd = y[:n], y[n:]
        B, c = mass_bias(q, qd)
        return np.concatenate([qd, np.linalg.solve(B, tau - c - b * qd)])

    y = np.concatenate([q0, qd0])
    out = np.empty((STEPS + 1, n))
    out[0] = q0
    for k in range(STEPS):
        t = k * DT
        sol = solve_ivp(rhs, (t, t + DT), y, method="DOP853", rtol=1e-12, atol=1e-12,
                        args=(profile(t),))
        assert sol.success
        y = sol.y[:, -1]
        out[k + 1] = y[:n]
    return out


def engine_run(engine, q0, qd0, profile):
    engine.reset(q0, qd0)
    out = np.empty((STEPS + 1, engine.spec.n))
    out[0] = engine.q
    for k in range(STEPS):
        engine.set_command(profile(engine.time))
        engine.step()
        out[k + 1] = engine.q
    return out


@pytest.mark.parametrize("name, friction", [("pr", 0.0), ("pr", 0.02), ("xyrr", 0.0)])
def test_10_s_open_loop_positions_match_an_independent_dop853_integration_to_1e_6(
        name, friction):
    spec = load_robot(name)
    b = np.full(spec.n, friction)
    engine = SimEngine(spec, physics_dt=DT, friction=b)
    mass_bias = MODELS[name](spec)
    q0, qd0 = start_state(name)
    profile = force_profile(name)
    sim = engine_run(engine, q0, qd0, profile)
    ref = reference_run(mass_bias, b, q0, qd0, profile)
    err = np.abs(sim - ref).max()
    print(f"{name} b={friction}: max |q_sim - q_ref| over {DURATION} s = {err:.3e}")
    assert err < 1e-6, err
    assert engine.time == pytest.approx(DURATION, abs=1e-12)
    assert engine.step_count == STEPS
    # The motion is nontrivial (the passive links turn, the base moves) and
    # stays away from the slide limits, where MuJoCo adds constraint forces.
    print(f"  ranges: {np.ptp(sim, axis=0)}, min {sim.min(axis=0)}, max {sim.max(axis=0)}")
    assert np.ptp(sim[:, -1]) > 1.0 and np.ptp(sim[:, 0]) > 0.1
    slides = [i for i, kind in enumerate(spec.joint_types) if kind != "hinge"]
    assert np.all(sim[:, slides] > spec.position_min[slides] + 1.0)
    assert np.all(sim[:, slides] < spec.position_max[slides] - 1.0)


@pytest.mark.parametrize("name", ["pr", "xyrr"])
def test_without_input_or_friction_kinetic_energy_is_conserved_to_1e_9_over_10_s(name):
    spec = load_robot(name)
    engine = SimEngine(spec, physics_dt=DT, friction=np.zeros(spec.n))
    mass_bias = MODELS[name](spec)
    q0, qd0 = start_state(name)
    qd0 = zero_momentum(mass_bias, q0, qd0, len(spec.actuated_indices))
    engine.reset(q0, qd0)
    e0 = kinetic_energy(mass_bias, q0, qd0)
    worst = 0.0
    for _ in range(STEPS // 10):
        engine.step(10)
        worst = max(worst, abs(kinetic_energy(mass_bias, engine.q, engine.qdot) - e0))
    print(f"{name}: E0 = {e0:.4f} J, max |E - E0| = {worst:.3e} J")
    assert worst < 1e-9 * max(e0, 1.0), worst
    assert engine.kinetic_energy() == pytest.approx(
        kinetic_energy(mass_bias, engine.q, engine.qdot), rel=1e-12)


@pytest.mark.parametrize("name", ["pr", "xyrr"])
def test_with_viscous_friction_kinetic_energy_decreases_at_every_step(name):
    spec = load_robot(name)
    engine = SimEngine(spec, physics_dt=DT, friction=np.full(spec.n, 0.02))
    mass_bias = MODELS[name](spec)
    q0, qd0 = start_state(name)
    engine.reset(q0, zero_momentum(mass_bias, q0, qd0, len(spec.actuated_indices)))
    energies = [kinetic_energy(mass_bias, engine.q, engine.qdot)]
    for _ in range(STEPS):
        engine.step()
        energies.append(kinetic_energy(mass_bias, engine.q, engine.qdot))
    energies = np.array(energies)
    assert np.all(np.diff(energies) < 0.0), np.diff(energies).max()
    assert energies[-1] < 0.9 * energies[0]
