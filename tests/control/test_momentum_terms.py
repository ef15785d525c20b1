"""The closed-form momentum terms the fault observer uses agree with MuJoCo's model."""

import numpy as np
import pytest

from uam_sim.mujoco_model import MuJoCoModel
from uam_control.models.pr_model import PRModel
from uam_control.models.xyrr_model import XYRRModel
from uam_common.robot_spec import load_robot


@pytest.mark.parametrize("robot,model_class", [("pr_full", PRModel), ("xyrr_full", XYRRModel)])
def test_closed_form_inertia_coriolis_and_coriolis_transpose_match_mujoco(robot, model_class):
    spec = load_robot(robot)
    reference, model = MuJoCoModel(spec), model_class.from_spec(spec)
    rng = np.random.default_rng(7)
    for _ in range(100):
        q, qdot = rng.uniform(-3, 3, spec.n), rng.uniform(-3, 3, spec.n)
        inertia, coriolis, gravity, ct = model.momentum_terms(q, qdot)
        np.testing.assert_allclose(inertia, reference.inertia(q), atol=1e-10)
        np.testing.assert_allclose(coriolis, reference.bias(q, qdot), atol=1e-10)
        np.testing.assert_allclose(ct, reference.coriolis_transpose_times_qdot(q, qdot),
                                   atol=1e-9)
        assert not gravity.any()
        # Skew symmetry: qdot^T (Mdot - 2C) qdot = 0, i.e. qdot.(C^T qdot) = qdot.(C qdot).
        assert qdot @ ct == pytest.approx(qdot @ coriolis, abs=1e-9)
