"""Which path the control laws run: their compiled kernels or their Python reference.

The per-tick numeric work of iterative steering (:mod:`.steering_kernels`), computed
torque (:mod:`.computed_torque_kernels`), the XYRR tracking law (:mod:`.dfl_kernels`) and
eq. (4) (:mod:`.pfl_kernels`) runs as numba kernels (:mod:`.jit`, compiled at start-up by
:func:`uam_control.kernels.compile_all`). Each of those laws keeps its Python code as the
reference: ``compiled=False`` runs it, ``compiled=None`` (the default) follows
:data:`COMPILED`, which a test sets to False to run whole closed-loop experiments on the
reference and compare.
"""

from __future__ import annotations

from uam_control.kernels.jit import AVAILABLE

__all__ = ["AVAILABLE", "COMPILED", "use_compiled"]

#: Laws built with ``compiled=None`` run their kernels (True) or their Python reference
#: (False). Read when a law is built, not per tick.
COMPILED = True


def use_compiled(compiled: bool | None) -> bool:
    """Whether a law built with ``compiled`` runs its kernels: ``compiled`` itself, or
    :data:`COMPILED` when None; False without numba (the references are faster than the
    kernels' Python functions)."""
    wanted = COMPILED if compiled is None else bool(compiled)
    return wanted and AVAILABLE
