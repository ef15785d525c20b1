"""MuJoCo's own ``mj_step`` as a C function that compiled (numba) code can call.

The Python binding ``mujoco.mj_step(model, data)`` costs a Python call per step; a loop
compiled with numba calls the same C function of the same ``libmujoco`` the binding
loaded, through ctypes, on the addresses of the binding's ``mjModel`` and ``mjData``
(``MjModel._address``, ``MjData._address``), so the steps are the binding's to the bit.
The arrays of the state (``data.qpos``, ``data.qvel``, ``data.ctrl``) are numpy views of
that ``mjData``: a compiled loop reads and writes them in place.

:data:`MJ_STEP` is None when the library cannot be found next to the binding (then the
callers run their Python loops).
"""

from __future__ import annotations

import ctypes
import glob
import os

import mujoco

__all__ = ["MJ_STEP", "addresses"]


def _load_mj_step():
    here = os.path.dirname(mujoco.__file__)
    libraries = sorted(glob.glob(os.path.join(here, "libmujoco.so*")))
    if not libraries:
        return None
    try:
        # RTLD_NOLOAD-like in effect: the binding has loaded this library already, so
        # dlopen returns that same copy (one MuJoCo in the process, one set of globals).
        function = ctypes.CDLL(libraries[0]).mj_step
    except (OSError, AttributeError):
        return None
    function.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    function.restype = None
    return function


#: ``mj_step(const mjModel* m, mjData* d)`` of the binding's libmujoco, or None.
MJ_STEP = _load_mj_step()


def addresses(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[int, int]:
    """``(mjModel*, mjData*)`` of the binding's objects, as integers for :data:`MJ_STEP`.

    The objects must outlive every call made with them (the caller holds them)."""
    return int(model._address), int(data._address)
