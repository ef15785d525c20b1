"""The 2R arm of the (RR)_a(RR)_u figure: reach, one continuous branch, IK against FK."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uam_experiments.rr_kinematics import choose_rr_arm, rr_forward_kinematics, \
    rr_inverse_kinematics


def _tip(base, l1, l2, th):
    """Forward kinematics written out independently of the module."""
    return base + np.stack([l1 * np.cos(th[:, 0]) + l2 * np.cos(th.sum(1)),
                            l1 * np.sin(th[:, 0]) + l2 * np.sin(th.sum(1))], axis=1)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rr_arm_reaches_the_whole_path_on_one_branch(seed):
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, 2000)
    centre = rng.uniform(-3, 3, 2)
    radius = rng.uniform(0.5, 3.0)
    path = centre + np.stack([radius * np.cos(2 * math.pi * s) + s * rng.uniform(-2, 2),
                              0.6 * radius * np.sin(2 * math.pi * s)], axis=1)
    base, l1, l2 = choose_rr_arm(path)
    r = np.hypot(*(path - base).T)
    assert r.max() < l1 + l2 and r.min() > abs(l1 - l2)   # strictly inside: no singularity
    for elbow in (+1, -1):
        th = rr_inverse_kinematics(path, base, l1, l2, elbow)
        assert np.all(elbow * th[:, 1] > 0)                 # one branch throughout
        assert np.max(np.abs(np.diff(th, axis=0))) < 0.1    # continuous
        np.testing.assert_allclose(_tip(base, l1, l2, th), path, atol=1e-9)


def test_rr_arm_for_a_path_that_does_not_move():
    path = np.tile([[1.0, 2.0]], (50, 1))
    base, l1, l2 = choose_rr_arm(path)
    r = np.hypot(*(path - base).T)
    assert l1 >= 0.5 and 0.0 < r.min() and r.max() < l1 + l2
    assert np.all(np.isfinite(rr_inverse_kinematics(path, base, l1, l2)))


@pytest.mark.parametrize("elbow", [+1, -1])
def test_forward_kinematics_inverts_the_inverse(elbow):
    rng = np.random.default_rng(3)
    base, l1, l2 = np.array([0.4, -1.2]), 1.3, 0.8
    th = np.stack([rng.uniform(-math.pi, math.pi, 200),
                   elbow * rng.uniform(0.05, math.pi - 0.05, 200)], axis=1)
    elbow_pt, tip = rr_forward_kinematics(base, l1, l2, th)
    np.testing.assert_allclose(tip, _tip(base, l1, l2, th), atol=1e-12)
    np.testing.assert_allclose(np.hypot(*(elbow_pt - base).T), l1, atol=1e-12)
    np.testing.assert_allclose(np.hypot(*(tip - elbow_pt).T), l2, atol=1e-12)
    back = rr_inverse_kinematics(tip, base, l1, l2, elbow)
    np.testing.assert_allclose(rr_forward_kinematics(base, l1, l2, back)[1], tip, atol=1e-9)
    np.testing.assert_allclose(back[:, 1], th[:, 1], atol=1e-6)
