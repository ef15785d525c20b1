"""The optimized swing-up on the archived (v1) leaderboard models, scored by the v1 score the
issue quotes (laws/gravity/swingup_trajectory.py, tvlqr.py).

The archived v1 tables (best: Pendubot 0.891, Acrobot 0.869, both MC-PILCO + LQR) were
made on other models than the robot files' current one: Pendubot double_pendulum
design_A.0/model_2.1, Acrobot design_C.0/model_3.1 (their parameters below, inertias about
the joint axes). The Acrobot's has I2 < m2 r2^2, a negative centroidal inertia no rigid
body has; but the joint-space dynamics depend only on I1 + m2 l1^2, I2 (axis), m2 r2 and
m1 r1 + m2 l1, so a rigid body with the same dynamics exists (mass moved from link 2's
tip toward its joint, and link 1 adjusted). Truth: the double_pendulum plant's own M(q)
and G(q) formulas with the published parameters; the leaderboard's simulation (RK4, 2 ms,
6 N m, 10 s) and its v1 score.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uam_control.laws.gravity.lqr_balance import LQRBalance
from uam_control.laws.gravity.swingup_trajectory import optimize_swingup
from uam_control.laws.gravity.tvlqr import TrajectoryTracking
from uam_control.models.rr_model import RRModel
from uam_control.models.rr_rollout import rollout
from uam_experiments.leaderboard_score import criteria, score

G = 9.81
#: name -> (actuated, m1, m2, l1, l2, r1, r2, I1, I2 about the axes), as published.
ARCHIVED = {
    "pendubot": (0, 0.5593806151425046, 0.6043459469186889, 0.3, 0.2, 0.3,
                 0.18377686083653508, 0.053470810264216295, 0.02392374528789766),
    "acrobot": (1, 0.6416937799349799, 0.563935954099688, 0.2, 0.3, 0.2,
                0.3212669909674605, 0.02671076499939512, 0.053878129629650884),
}
QUOTED_V1_BEST = {"pendubot": 0.891, "acrobot": 0.869}


def rigid_equivalent(m1, m2, l1, r1, r2, I1, I2, r2_new=0.25) -> RRModel:
    """An RRModel (centroidal inertias >= 0) with the published parameters' dynamics: the
    parameters themselves when their centroidal inertias are >= 0 (the Pendubot's)."""
    if I1 >= m1 * r1 ** 2 and I2 >= m2 * r2 ** 2:
        return RRModel(m1=m1, m2=m2, r1=r1, r2=r2, I1=I1 - m1 * r1 ** 2, I2=I2 - m2 * r2 ** 2,
                       l1=l1, gravity=(G, 0.0))
    b = m2 * r2                                  # m2 r2 is kept, with r2' = r2_new
    m2_new = b / r2_new
    I1_axis = I1 + (m2 - m2_new) * l1 ** 2       # keeps I1 + m2 l1^2
    r1_new = (m1 * r1 + (m2 - m2_new) * l1) / m1  # keeps m1 r1 + m2 l1
    return RRModel(m1=m1, m2=m2_new, r1=r1_new, r2=r2_new, I1=I1_axis - m1 * r1_new ** 2,
                   I2=I2 - b * r2_new, l1=l1, gravity=(G, 0.0))


def published_M_G(p, q):
    """double_pendulum's plant.py mass matrix and gravity vector (Ir = 0), q = 0 hanging."""
    _, m1, m2, l1, _, r1, r2, I1, I2 = p
    c2 = math.cos(q[1])
    M = np.array([[I1 + I2 + m2 * l1 ** 2 + 2 * m2 * l1 * r2 * c2, I2 + m2 * l1 * r2 * c2],
                  [I2 + m2 * l1 * r2 * c2, I2]])
    Gq = np.array([-m1 * G * r1 * math.sin(q[0]) - m2 * G * (l1 * math.sin(q[0])
                                                              + r2 * math.sin(q[0] + q[1])),
                   -m2 * G * r2 * math.sin(q[0] + q[1])])
    return M, Gq


@pytest.fixture(scope="module", params=list(ARCHIVED))
def archived(request):
    p = ARCHIVED[request.param]
    a, m1, m2, l1, l2, r1, r2, I1, I2 = p
    model = rigid_equivalent(m1, m2, l1, r1, r2, I1, I2)
    return request.param, p, model


def test_the_rigid_equivalent_has_the_published_dynamics(archived):
    name, p, model = archived
    assert model.I1 >= 0.0 and model.I2 >= 0.0
    if name == "acrobot":                       # the published one has no rigid body
        assert p[8] < p[2] * p[6] ** 2
    for q in np.random.default_rng(0).uniform(-math.pi, math.pi, (10, 2)):
        M, Gq = published_M_G(p, q)
        np.testing.assert_allclose(model.inertia(q), M, atol=1e-14)
        # (the plant's G is the force of gravity on the joints, -dV/dq: ours is dV/dq)
        np.testing.assert_allclose(model.gravity_torque(q), -Gq, atol=1e-13)


def test_on_the_archived_models_the_swing_up_beats_the_quoted_v1_best(archived):
    name, p, model = archived
    a, l1, l2 = p[0], p[3], p[4]
    plan = optimize_swingup(model, a, effort_limit=6.0, l2=l2)
    law = TrajectoryTracking(model, plan, effort_limit=6.0,
                             balance=LQRBalance(model, a, effort_limit=6.0))
    limit = [0.0, 0.0]
    limit[a] = 6.0
    run = rollout(model, law, np.zeros(4), 10.0, effort_limit=limit)
    values = criteria(run.T, run.X, run.U, l1, l2)
    assert values["success"]
    assert score(values, "v1") > QUOTED_V1_BEST[name]
