"""Iterative steering with noisy sensors (``steering.velocity_noise``).

The plant is the independent ERRATA plant of tests/pr_plant.py (the paper's robot and
goal, Figs. 9-11). The law sees its state as the controller core shows it: Gaussian
noise of std 1e-4 on every position and velocity, positions through the core's
complementary filter (50 rad/s). Near the goal the passive velocity is of the order of
that noise; decided from raw samples the law leaves the contraction region for nothing
and starts over (it did for 300 s in ``pr_setpoint``). With ``velocity_noise`` it filters
the velocities, averages the passive state over a short coast before each decision near
the goal, and brakes a residual passive velocity it cannot contract any more.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pr_plant
from uam_control.estimation.position_filter import PositionFilter
from uam_control.laws.steering.iterative_steering import IterativeSteering
from uam_control.laws.steering.settings import SteeringSettings
from uam_control.models.pr_model import PRModel

P = math.pi
Q0, GOAL = (1.0, -P / 4), (0.0, P / 4)
NOISE = 1e-4


class NoisySensors:
    """The law behind noisy encoders and the core's position filter (``update`` only);
    keeps the true state from the law's first hold on, the supervisor's view of success."""

    def __init__(self, law, seed):
        self.law = law
        self.rng = np.random.default_rng(seed)
        self.positions = PositionFilter(50.0)
        self.hold_time = None
        self.after_hold = []        # (t, q1, q2, q1', q2') true, from the first hold

    def update(self, t, q, qdot):
        if self.hold_time is not None:
            self.after_hold.append((t, *q, *qdot))
        measured_q = q + NOISE * self.rng.standard_normal(2)
        measured_qdot = qdot + NOISE * self.rng.standard_normal(2)
        out = self.law.update(t, self.positions(t, measured_q, measured_qdot), measured_qdot)
        if self.hold_time is None and out.phase == "hold":
            self.hold_time = t
        return out


def regulate(velocity_noise, seed, duration):
    law = IterativeSteering(PRModel(), GOAL, SteeringSettings(velocity_noise=velocity_noise),
                            effort_limit=100.0, control_period=1e-3, q1_limits=(-10.0, 10.0))
    sensors = NoisySensors(law, seed)
    run = pr_plant.run(sensors, Q0, (0.0, 0.0), duration, substep=5e-4, effort_limit=100.0)
    return law, sensors, run


def approaches(law):
    """Transitions entered after the first contraction started: new approaches."""
    names = [p.phase.value for p in law.phases]
    first = names.index("contraction") if "contraction" in names else len(names)
    return names[first:].count("transition")


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_with_1e4_sensor_noise_the_goal_is_reached_and_stays_within_1e3_for_5_s(seed):
    # 1e-3 and 5 s: the supervisor's default goal tolerances and long settle time, which
    # count a goal as reached when a law cannot call itself done at its own tolerances.
    law, sensors, run = regulate(NOISE, seed, duration=65.0)
    assert run.nonfinite == 0 and run.over_limit == 0
    assert sensors.hold_time is not None and sensors.hold_time < 60.0, law.phases
    window = np.array([s for s in sensors.after_hold if s[0] <= sensors.hold_time + 5.0])
    assert window[-1, 0] >= sensors.hold_time + 4.99
    errors = np.abs(np.column_stack([
        window[:, 1] - GOAL[0],
        [pr_plant.angle_error(q2, GOAL[1]) for q2 in window[:, 2]],
        window[:, 3], window[:, 4]]))
    assert errors.max() < 1e-3, errors.max(axis=0)


def test_deciding_from_raw_velocities_the_same_noise_keeps_starting_over():
    law, sensors, _ = regulate(0.0, 1, duration=60.0)
    assert approaches(law) >= 3 and sensors.hold_time is None, law.phases
    filtered, sensors, _ = regulate(NOISE, 1, duration=60.0)
    assert sensors.hold_time is not None and approaches(filtered) < approaches(law)
