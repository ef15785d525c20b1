"""The one place that compiles per-sample kernels with numba, and compiles them all at start-up.

The per-sample work of the observers and detectors runs on arrays of 2 to 5 numbers, where
numpy's call overhead (~1 us per ufunc, reduction or small allocation) is what costs, not
the arithmetic. A kernel is a plain function on float64 arrays and scalars, written with
explicit loops, that :func:`kernel` compiles with numba. The Python function stays
available as ``kernel_function.py_func``: it is the reference the tests compare the
compiled code with, and what a class runs with ``compiled=False``.

Compilation happens on the first call of a signature (seconds), or is loaded from numba's
on-disk cache (``cache=True``: ``__pycache__`` next to the module, or the user's cache
directory when that is not writable, e.g. an installed copy owned by another user). A
node or runner calls :func:`compile_all` at start-up so that no call in the control loop
compiles: it compiles every registered kernel for the argument types the real code passes
(writable C-contiguous float64 arrays of 1 to 3 dimensions, float, int and bool scalars).
Callers keep to those types (a view with strides, a read-only or an integer array would
make numba compile another specialization in the loop).

Compile options: ``nogil`` (the kernels touch no Python object, other threads run
meanwhile), ``fastmath=False`` (IEEE arithmetic: the results equal the reference to
rounding) and ``error_model="numpy"`` (a division by zero gives inf or nan as it does with
numpy arrays, instead of raising ZeroDivisionError: the reference runs on numpy scalars).

Without numba (not installed) :func:`kernel` returns the Python function itself, so the
classes work unchanged, only slower; :data:`AVAILABLE` says which.
"""

from __future__ import annotations

import time
from typing import Callable, Iterable

import numpy as np

try:  # numba is an optional speed-up: everything runs on the Python references without it
    import numba
except ImportError:  # pragma: no cover - exercised only where numba is missing
    numba = None

__all__ = ["AVAILABLE", "OPTIONS", "kernel", "compile_all", "registered", "expected_signatures",
           "as_carray", "vec", "mat", "stack", "flags"]

#: Whether the kernels are compiled (numba importable).
AVAILABLE = numba is not None

#: Options of every kernel's ``numba.njit``.
OPTIONS = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")

#: ``(kernel, examples)``: every registered kernel and the callable that returns the
#: argument tuples it is compiled for.
_REGISTRY: list[tuple[object, Callable[[], Iterable[tuple]]]] = []


_FLOAT64 = np.dtype(np.float64)


def as_carray(value) -> np.ndarray:
    """``value`` as a writable C-contiguous float64 array: itself when it is one (the
    common case, ~0.2 us), else a copy.

    The kernels are compiled for such arrays; a strided view, a read-only array (e.g.
    ``np.broadcast_to``, a buffer of a message) or an integer one would make numba
    compile another specialization in the loop. The shape is left as it is.
    """
    # (``==``, not ``is``: an equal dtype need not be the same object, e.g. after pickling)
    if type(value) is np.ndarray and value.dtype == _FLOAT64 and value.flags.carray:
        return value
    return np.array(value, dtype=np.float64, order="C")


def vec(n: int = 2) -> np.ndarray:
    """Example argument: a writable C-contiguous float64 vector, shape (n,)."""
    return np.zeros(n)


def mat(rows: int = 2, n: int = 2) -> np.ndarray:
    """Example argument: a writable C-contiguous float64 matrix, shape (rows, n)."""
    return np.zeros((rows, n))


def stack(m: int = 1, n: int = 2) -> np.ndarray:
    """Example argument: ``m`` matrices of shape (n, n) in one C array, shape (m, n, n)."""
    return np.zeros((m, n, n))


def flags(n: int = 2, rows: int = 0) -> np.ndarray:
    """Example argument: a writable C-contiguous boolean array, shape (n,) or (rows, n)."""
    return np.zeros((rows, n) if rows else n, dtype=bool)


def kernel(examples: Callable[[], Iterable[tuple]]):
    """Decorator: compile a plain function with numba and register it for :func:`compile_all`.

    Parameters
    ----------
    examples : callable
        ``examples()`` -> iterable of argument tuples whose numba types are the
        signatures the real code calls the kernel with (built from :func:`vec`,
        :func:`mat`, :func:`stack`, :func:`flags` and Python ``float``, ``int``, ``bool``
        scalars; only their types matter, the kernel is not run on them). Called only by
        :func:`compile_all`, so importing a kernel module allocates nothing.

    Returns
    -------
    callable
        The numba dispatcher (lazy: compiles, or loads from the cache, on the first call
        of a new signature); ``.py_func`` is the Python function. Without numba, the
        Python function itself with ``py_func`` pointing to itself.
    """
    def wrap(func):
        if numba is None:
            func.py_func = func
            compiled = func
        else:
            compiled = numba.njit(**OPTIONS)(func)
        _REGISTRY.append((compiled, examples))
        return compiled
    return wrap


def registered() -> list:
    """Every registered kernel (numba dispatchers, or Python functions without numba)."""
    return [compiled for compiled, _ in _REGISTRY]


def expected_signatures(compiled) -> set:
    """The signatures (tuples of numba types) :func:`compile_all` compiles ``compiled``
    for: a call of any other makes numba compile in the loop. Empty without numba."""
    if numba is None:
        return set()
    return {tuple(numba.typeof(arg) for arg in args)
            for kernel_, examples in _REGISTRY if kernel_ is compiled for args in examples()}


def compile_all() -> float:
    """Compile (or load from numba's cache) every registered kernel for its signatures.

    Kernel modules register themselves when imported; :mod:`uam_control.kernels` imports
    all of them, so calling this through the package covers every kernel. Call it once
    at start-up, before the control loop.

    Returns
    -------
    float
        Wall time it took, s (about 0 with nothing to do or without numba).
    """
    started = time.perf_counter()
    if numba is not None:
        for compiled, examples in _REGISTRY:
            for args in examples():
                compiled.compile(tuple(numba.typeof(arg) for arg in args))
    return time.perf_counter() - started
