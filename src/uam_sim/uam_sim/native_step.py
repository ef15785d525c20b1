"""Where MuJoCo's C library is, for compiled (numba) code that calls its ``mj_step``.

The Python binding ``mujoco.mj_step(model, data)`` costs a Python call per step; a loop
compiled with numba calls the same C function of the same ``libmujoco`` the binding
loaded, on the addresses of the binding's ``mjModel`` and ``mjData``
(``MjModel._address``, ``MjData._address``), so the steps are the binding's to the bit.
The arrays of the state (``data.qpos``, ``data.qvel``, ``data.ctrl``) are numpy views of
that ``mjData``: a compiled loop reads and writes them in place.

:data:`LIBRARY` is None when the library is not found next to the binding (then the
callers run their Python loops).
"""

from __future__ import annotations

import glob
import os

import mujoco

__all__ = ["LIBRARY", "addresses"]


def _library() -> str | None:
    """The libmujoco this process has mapped (the binding's), else the one beside it."""
    try:
        with open("/proc/self/maps") as maps:
            mapped = {line.split()[-1] for line in maps if "libmujoco" in line}
    except OSError:
        mapped = set()
    mapped = [path for path in mapped if os.path.isfile(path)]
    if len(mapped) == 1:
        return mapped[0]
    found = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
    return found[0] if len(found) == 1 else None


#: Path of the libmujoco the binding loaded, or None.
LIBRARY = _library()


def addresses(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[int, int]:
    """``(mjModel*, mjData*)`` of the binding's objects, as integers for ``mj_step``.

    The objects must outlive every call made with them (the caller holds them)."""
    return int(model._address), int(data._address)
