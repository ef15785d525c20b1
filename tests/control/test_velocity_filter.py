"""The velocity Kalman filter iterative steering decides through (estimation.velocity_filter).

Truth: the scalar Riccati recursion of the filter's own model (its steady-state variance,
computed here independently), and a simulated velocity whose acceleration is known.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uam_control.estimation.velocity_filter import VelocityFilter

DT = 1e-3


def steady_variance(s, sigma_a, dt=DT, steps=20000):
    """Posterior variance of a scalar random-walk Kalman filter, by iterating its
    Riccati equation (process std ``dt sigma_a`` per step, measurement std ``s``)."""
    p = s * s
    for _ in range(steps):
        p_minus = p + (dt * sigma_a) ** 2
        p = p_minus * s * s / (p_minus + s * s)
    return p


def test_without_declared_noise_the_measurement_passes_through_unchanged():
    f = VelocityFilter(0.0)
    assert not f.enabled
    for k, v in enumerate((0.3, -1.0, 7.5)):
        assert f(k * DT, v, 100.0) == v


def test_with_an_exact_prediction_the_noise_left_is_the_riccati_one_and_unbiased():
    s, floor = 1e-4, 2e-3
    f = VelocityFilter(s, relative_uncertainty=0.3, acceleration_floor=floor)
    rng = np.random.default_rng(5)
    v, errors = 0.2, []
    for k in range(20000):
        a = 0.05 * math.sin(3.0 * k * DT)          # known, small: the floor dominates
        v += a * DT
        estimate = f(k * DT, v + s * rng.standard_normal(), a)
        if k > 2000:
            errors.append(estimate - v)
    errors = np.asarray(errors)
    theory = math.sqrt(steady_variance(s, floor + 0.3 * 0.025))
    assert errors.std() < 0.25 * s                                 # 4x less than raw
    assert errors.std() == pytest.approx(theory, rel=0.35)
    assert abs(errors.mean()) < 4 * errors.std() / math.sqrt(len(errors) / 50)
    assert f.std == pytest.approx(theory, rel=0.35)


def test_an_acceleration_it_was_not_told_of_biases_it_by_about_noise_times_miss_over_floor():
    s, floor, miss = 1e-4, 2e-3, 1e-3
    f = VelocityFilter(s, relative_uncertainty=0.0, acceleration_floor=floor)
    v = 0.0
    for k in range(5000):
        v += miss * DT                               # the filter is told a = 0
        estimate = f(k * DT, v, 0.0)
    assert v - estimate == pytest.approx(s * miss / floor, rel=0.1)


def test_while_the_robot_accelerates_the_gain_is_near_one_and_the_measurement_wins():
    f = VelocityFilter(1e-4)
    for k in range(100):
        f(k * DT, 1.0 + k * DT * 5.0, 5.0)
    assert f.gain > 0.9


def test_a_gap_or_time_going_back_restarts_on_the_measurement():
    f = VelocityFilter(1e-4)
    for k in range(50):
        f(k * DT, 0.0, 0.0)
    assert f(0.5, 3.0, 0.0) == 3.0                   # 0.45 s gap
    assert f(0.2, -1.0, 0.0) == -1.0                 # back in time


@pytest.mark.parametrize("field,kwargs", [
    ("noise_std", {"noise_std": -1e-4}),
    ("noise_std", {"noise_std": math.nan}),
    ("relative_uncertainty", {"noise_std": 1e-4, "relative_uncertainty": -0.1}),
    ("acceleration_floor", {"noise_std": 1e-4, "acceleration_floor": math.inf}),
])
def test_a_bad_parameter_is_refused_naming_it(field, kwargs):
    with pytest.raises(ValueError, match=field):
        VelocityFilter(**kwargs)
