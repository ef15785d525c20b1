"""Iterative steering with a wrong model: the online k2 estimate (``adapt_k2``).

The plant is the independent ERRATA plant of tests/pr_plant.py with the paper's robot
(k2 = J2 / (m2 d2) = 1.25 / 0.5 = 2.5 m); the controller's model has its inertia or its
masses off by 10-15 %, so its own k2 is wrong. The passive row of the plant,
``q2'' = sin(q2) q1'' / k2``, is what the estimate relies on; the truth it is compared
with is the plant's k2, computed here from the plant's parameters.
"""

from __future__ import annotations

import math

import pytest

import pr_plant
from uam_control.laws.steering.iterative_steering import IterativeSteering
from uam_control.laws.steering.settings import SteeringSettings
from uam_control.models.pr_model import PRModel

P = math.pi
Q0, GOAL = (1.0, -P / 4), (0.0, P / 4)          # the paper's example (Figs. 9-11)
PLANT_K2 = (pr_plant.I2 + pr_plant.M2 * pr_plant.D2 ** 2) / (pr_plant.M2 * pr_plant.D2)
SUB = 2.5e-4


def regulate(model, adapt, duration, friction=(0.0, 0.0)):
    law = IterativeSteering(model, GOAL, SteeringSettings(adapt_k2=adapt), effort_limit=100.0,
                            control_period=1e-3, q1_limits=(-10.0, 10.0))
    run = pr_plant.run(law, Q0, (0.0, 0.0), duration, friction=friction, substep=SUB,
                       effort_limit=100.0, stop_after_done=1.0)
    return law, run


def reached(run):
    return (run.done_time is not None and abs(run.x[0] - GOAL[0]) < 1e-3
            and abs(pr_plant.angle_error(run.x[1], GOAL[1])) < 1e-3
            and abs(run.x[2]) < 1e-3 and abs(run.x[3]) < 1e-3)


def test_the_plant_k2_is_the_papers():
    assert PLANT_K2 == pytest.approx(2.5)


def test_an_inertia_15_percent_low_is_learned_and_the_goal_reached():
    model = PRModel(I2=0.85)                       # k2 = 1.1 / 0.5 = 2.2 m, 12 % low
    assert model.k2 == pytest.approx(2.2)
    law, run = regulate(model, adapt=True, duration=60.0)
    assert reached(run), run.phases
    assert run.nonfinite == 0 and run.over_limit == 0
    # The PFL gain error of this model is below 2 % (its J2 enters only through
    # m2^2 d2^2 sin^2 q2 / J2 of the effective mass), so the estimate is the plant's k2.
    assert law.k2 == pytest.approx(PLANT_K2, rel=0.02)
    assert any("estimated from the passive response" in n for n in run.notes)


def test_without_the_estimate_the_same_model_loops_and_misses_the_goal():
    law, run = regulate(PRModel(I2=0.85), adapt=False, duration=60.0)
    assert not reached(run)
    assert law.k2 == pytest.approx(2.2)


def test_masses_10_percent_high_and_inertia_10_percent_low_reach_the_goal():
    model = PRModel(m1=1.1, m2=1.1, I2=0.9)        # k2 = 2.136 m, 15 % low
    law, run = regulate(model, adapt=True, duration=60.0)
    assert reached(run), run.phases
    # The estimate is the *effective* k2 of the commanded acceleration: this model's PFL
    # realises (2.2 - 0.257 s^2) / (2 - 0.2 s^2) a on q1, 1.09 a at sin^2 q2 = 1/2, so
    # k2 / 1.09 = 2.29 m, between the model's and the plant's.
    assert law.k2 == pytest.approx(PLANT_K2 / 1.09, rel=0.03)


def test_with_the_exact_model_the_estimate_changes_nothing():
    exact, run_exact = regulate(PRModel(), adapt=True, duration=40.0)
    plain, run_plain = regulate(PRModel(), adapt=False, duration=40.0)
    assert exact.k2 == pytest.approx(PLANT_K2, rel=1e-3)
    assert reached(run_exact) and reached(run_plain)
    assert len(exact.iterations) == len(plain.iterations)
    assert run_exact.done_time == pytest.approx(run_plain.done_time, abs=0.05)


def test_unmodelled_friction_is_told_apart_from_a_wrong_k2():
    # b1 = b2 = 0.02 in the plant only: friction slows q2 during the alignment, which a
    # one-parameter fit would read as a 9 % larger k2; the coasts separate the two.
    law, run = regulate(PRModel(), adapt=True, duration=80.0, friction=(0.02, 0.02))
    assert reached(run), run.phases
    assert law.k2 == pytest.approx(PLANT_K2, rel=0.01)
    j2 = pr_plant.I2 + pr_plant.M2 * pr_plant.D2 ** 2
    assert -law.passive_friction_estimate == pytest.approx(0.02 / j2, rel=0.15)
