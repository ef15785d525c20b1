"""Kernel of the fault detector's per-sample arithmetic (see
:mod:`uam_control.faults.fault_detection`).

The residual's own first-order filter applied to the model-error bound and to the
demanded effort, the thresholds, and the two tests each joint's logic reads (checkable:
demand above threshold; residual above threshold). The logic of detections, windows and
fits stays Python.
"""

from __future__ import annotations

import math

from uam_control.kernels.jit import flags, kernel, mat, vec

__all__ = ["detector_step"]


@kernel(lambda: [(1.0, True, vec(), vec(), vec(), vec(), vec(), True, 1.0, 1.0, 1.0, vec(),
                  vec(), mat(4), flags(rows=2))])
def detector_step(dt, filtering, gain, b, u, r, noise, has_noise, floor, sigmas, margin,
                  bound, demand, out, tests):
    """Filtered bound and demand, thresholds and the per-joint tests of one sample.

    Parameters
    ----------
    dt : float
        s, the interval the sample covers; used only with ``filtering``.
    filtering : bool
        Filter ``b`` and ``|u|`` over ``dt`` (False: the first sample, without an interval:
        the filters keep their values).
    gain : ndarray, shape (n,)
        Residual gains K, 1/s.
    b, u, r : ndarray, shape (n,)
        The model-error bound, the effort the observer was told, the residual (N or N m).
    noise : ndarray, shape (n,)
        Std of the residual's noise, N or N m; read only with ``has_noise``.
    has_noise : bool
    floor, sigmas, margin : float
        ``threshold_floor`` (N or N m), ``noise_sigmas``, ``bound_margin``.
    bound, demand : ndarray, shape (n,)
        ``F[b]`` and ``F[|u|]`` at the last sample (read only).
    out : ndarray, shape (4, n)
        Written: rows ``F[b]``, ``F[|u|]``, the noise floor and the thresholds
        ``floor + sigmas noise + margin F[b]`` (N or N m).
    tests : ndarray of bool, shape (2, n)
        Written: ``F[|u|] > threshold`` (checkable) and ``|r| > threshold`` (above).
    """
    n = r.shape[0]
    for i in range(n):
        if filtering:
            a = math.exp(-gain[i] * dt)
            filtered = a * bound[i] + (1.0 - a) * b[i]
            demanded = a * demand[i] + (1.0 - a) * abs(u[i])
        else:
            filtered, demanded = bound[i], demand[i]
        noise_floor = floor + (sigmas * noise[i] if has_noise else 0.0)
        th = noise_floor + margin * filtered
        out[0, i] = filtered
        out[1, i] = demanded
        out[2, i] = noise_floor
        out[3, i] = th
        tests[0, i] = demanded > th
        tests[1, i] = abs(r[i]) > th
