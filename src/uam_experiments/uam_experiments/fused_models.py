"""The closed-form models whose momentum terms the offline compiled loop has
(:mod:`uam_control.kernels.model_kernels`): which one a set of models is, and their
parameters as the kernels take them."""

from __future__ import annotations

import numpy as np

from uam_control.kernels.computed_torque_kernels import pr_parameters, xyrr_parameters
from uam_control.models.pr_model import PRModel
from uam_control.models.xyrr_model import XYRRModel

from uam_experiments import fused_state as _state

__all__ = ["closed_form", "model_parameters"]

#: model class -> (the loop's ``I_MODEL_KIND``, its parameters)
_CLOSED_FORMS = {PRModel: (_state.MODEL_PR, pr_parameters),
                 XYRRModel: (_state.MODEL_XYRR, xyrr_parameters)}


def closed_form(models):
    """The loop's kind of ``models`` if all are of one closed form (the class itself, not
    a subclass), else None."""
    kinds = {_CLOSED_FORMS.get(type(m), (None,))[0] for m in models}
    return kinds.pop() if len(kinds) == 1 else None


def model_parameters(models) -> np.ndarray:
    """The kernels' parameters of ``models`` (one closed form), one row each."""
    return np.array([_CLOSED_FORMS[type(m)][1](m) for m in models])
