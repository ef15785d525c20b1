"""Compiled kernel of the DFL tracking tick of the (XY)_a(RR)_u robot (paper Sect. VI).

:func:`dfl_track` is the numeric part of :meth:`~uam_control.laws.dfl.flat_tracking.
FlatTracking._track` in one call: the plan's flat outputs at ``s``, ``s + h/2``, ``s + h``,
the flat outputs of the measured state (:meth:`~uam_control.laws.dfl.flat_outputs.
XYRRFlatness.forward_abs`), the exact error flow, the inverse flatness map at mid-period,
the linearizing input, the PFL (4) of the :class:`~uam_control.models.xyrr_model.
XYRRModel`, the compensator state predicted for the next tick, the plan's joint
reference at ``s`` (anchored to the plan's angle grid) and the clip to the force bounds.
The formulas are those of :mod:`uam_control.laws.dfl.flat_outputs` and
:meth:`XYRRModel.pfl_effort_xy`, term for term, and the plan's polynomials and the error
flow are evaluated as the reference does (libm's pow, then BLAS through ``np.dot``): the
tick is ill-conditioned (the inverse flatness map divides by small jets; a Horner
evaluation of the plan, or a summation loop instead of BLAS, moves the effort by up to
~1e-10 relative), so the kernel reproduces the reference's rounding instead, which makes
the two agree to the bit where numba's BLAS (scipy's OpenBLAS) and numpy's compute alike.

The Python reference raises ZeroDivisionError at a singular state where the kernel, with
numpy's error model, gets inf or NaN: the kernel reports any zero divisor and any
non-finite result, and the law then runs its reference for that tick, which stops
tracking exactly as before.

The helpers are private to this module on purpose: numba's cache of a kernel is keyed on
its own file, so a change in a helper of another module would not recompile it.
"""

from __future__ import annotations

import math

import numpy as np

from uam_control.kernels.jit import kernel, vec

__all__ = ["dfl_track", "dfl_parameters", "dfl_workspace", "pfl_xy", "clip_xy", "OUT_SIZE"]

#: Length of :func:`dfl_track`'s output vector.
OUT_SIZE = 45

_TWO_PI = 2.0 * math.pi


def _no_examples():
    return ()


def dfl_workspace(P) -> tuple:
    """The scratch arrays :func:`dfl_track` works in, for a plan whose polynomial matrix
    is ``P`` (shape (k, 14)): allocated once by its caller, so that a tick allocates
    nothing."""
    return (np.empty((3, P.shape[0])), np.empty((3, P.shape[1])), np.empty(12),
            np.empty(12), np.empty(26))


def dfl_parameters(flatness, model, period, xi1_sign, c34_sign, duration,
                   effort_limit) -> np.ndarray:
    """Pack a tracking law's constants for :func:`dfl_track`.

    Parameters
    ----------
    flatness : XYRRFlatness
        ``l3, k4, lambda34, k4 - lambda34`` (m).
    model : XYRRModel
        PFL constants ``h3, h4`` (kg m), ``J3, J4`` (kg m^2), ``M_x, M_y`` (kg),
        ``friction`` (4).
    period : float
        Control period h (s).
    xi1_sign, c34_sign : float
        Branches of the inverse flatness map (+-1).
    duration : float
        Plan duration T (s).
    effort_limit : sequence of float
        Bounds of ``(tau_x, tau_y)`` (N); 0: none.

    Returns
    -------
    ndarray, shape (20,)
    """
    b = model.friction
    return np.array((flatness.l3, flatness.k4, flatness.lam, flatness.kap, model.h3, model.h4,
                     model.J3, model.J4, model.M_x, model.M_y, b[0], b[1], b[2], b[3],
                     period, xi1_sign, c34_sign, duration, effort_limit[0], effort_limit[1]),
                    dtype=np.float64)


@kernel(_no_examples)
def _jet(p, th3, th4, w3, w4, x0, x1, x2, x3):
    """:meth:`XYRRFlatness.jet_abs` plus a zero-divisor flag (last entry)."""
    kap = p[3]
    c4, s4 = math.cos(th4), math.sin(th4)
    D = th3 - th4
    cD, sD = math.cos(D), math.sin(D)
    bad = cD == 0.0 or cD * cD == 0.0 or kap == 0.0
    t = sD / cD
    sec2 = 1.0 / (cD * cD)
    Om = w3 - w4
    mu = x0 / kap + w4 * w4
    p2 = -t * mu
    mud = x1 / kap + 2.0 * w4 * p2
    td = Om * sec2
    p3 = -(td * mu + t * mud)
    w4sq = w4 * w4
    A3 = x1
    B3 = w4 * x0
    A4 = x2 - w4sq * x0
    B4 = p2 * x0 + 2.0 * w4 * x1
    A5 = x3 - 3.0 * w4 * p2 * x0 - 3.0 * w4sq * x1
    B5 = p3 * x0 + 3.0 * p2 * x1 + 3.0 * w4 * x2 - w4sq * w4 * x0
    return (c4, s4, cD, sD, t, sec2, Om, mu, p2, mud, td, p3, A3, A4, A5, B3, B4, B5, bad)


@kernel(_no_examples)
def _forward(p, Z, x, y, th3, th4, xd, yd, w3, w4, x0, x1, x2, x3):
    """:meth:`XYRRFlatness.forward_abs` into ``Z`` (12,); True if a divisor was 0."""
    l3, k4 = p[0], p[1]
    c3, s3 = math.cos(th3), math.sin(th3)
    (c4, s4, _, _, _, _, _, _, _, _, _, _, A3, A4, A5, B3, B4, B5, bad) = _jet(
        p, th3, th4, w3, w4, x0, x1, x2, x3)
    Z[0] = x + l3 * c3 + k4 * c4
    Z[1] = y + l3 * s3 + k4 * s4
    Z[2] = xd - l3 * w3 * s3 - k4 * w4 * s4
    Z[3] = yd + l3 * w3 * c3 + k4 * w4 * c4
    Z[4] = x0 * c4
    Z[5] = x0 * s4
    Z[6] = A3 * c4 - B3 * s4
    Z[7] = A3 * s4 + B3 * c4
    Z[8] = A4 * c4 - B4 * s4
    Z[9] = A4 * s4 + B4 * c4
    Z[10] = A5 * c4 - B5 * s4
    Z[11] = A5 * s4 + B5 * c4
    return bad


@kernel(_no_examples)
def _inverse(p, Z, xi1_sign, c34_sign):
    """:meth:`XYRRFlatness.inverse_abs` of ``Z`` (12,): 12 floats and a zero-divisor flag."""
    l3, k4, kap = p[0], p[1], p[3]
    z2x, z2y = Z[4], Z[5]
    th4 = math.atan2(xi1_sign * z2y, xi1_sign * z2x)
    c4, s4 = math.cos(th4), math.sin(th4)
    x0 = c4 * z2x + s4 * z2y
    A3, B3 = c4 * Z[6] + s4 * Z[7], c4 * Z[7] - s4 * Z[6]
    A4, B4 = c4 * Z[8] + s4 * Z[9], c4 * Z[9] - s4 * Z[8]
    A5, B5 = c4 * Z[10] + s4 * Z[11], c4 * Z[11] - s4 * Z[10]
    x1 = A3
    w4 = B3 / x0
    w4sq = w4 * w4
    x2 = A4 + w4sq * x0
    p2 = (B4 - 2.0 * w4 * x1) / x0
    mu = x0 / kap + w4sq
    bad = x0 == 0.0 or mu == 0.0 or kap == 0.0
    t = -p2 / mu
    D = math.atan(t)
    if c34_sign < 0:
        D = D + math.pi
    th3 = th4 + D
    x3 = A5 + 3.0 * w4 * p2 * x0 + 3.0 * w4sq * x1
    p3 = (B5 - 3.0 * p2 * x1 - 3.0 * w4 * x2 + w4sq * w4 * x0) / x0
    mud = x1 / kap + 2.0 * w4 * p2
    td = -(p3 + t * mud) / mu
    w3 = w4 + td / (1.0 + t * t)
    c3, s3 = math.cos(th3), math.sin(th3)
    return (Z[0] - l3 * c3 - k4 * c4, Z[1] - l3 * s3 - k4 * s4, th3, th4,
            Z[2] + l3 * w3 * s3 + k4 * w4 * s4, Z[3] - l3 * w3 * c3 - k4 * w4 * c4,
            w3, w4, x0, x1, x2, x3, bad)


@kernel(_no_examples)
def _xi_from_flat(Z, xi1_sign, out):
    """:meth:`XYRRFlatness.xi_from_flat_abs` into ``out`` (4,); True if a divisor was 0."""
    z2x, z2y = Z[4], Z[5]
    r = math.sqrt(z2x * z2x + z2y * z2y)
    c4, s4 = xi1_sign * z2x / r, xi1_sign * z2y / r
    x0 = xi1_sign * r
    A3, B3 = c4 * Z[6] + s4 * Z[7], c4 * Z[7] - s4 * Z[6]
    A4, B4 = c4 * Z[8] + s4 * Z[9], c4 * Z[9] - s4 * Z[8]
    A5 = c4 * Z[10] + s4 * Z[11]
    x1 = A3
    w4 = B3 / x0
    p2 = (B4 - 2.0 * w4 * x1) / x0
    out[0] = x0
    out[1] = x1
    out[2] = A4 + w4 * w4 * x0
    out[3] = A5 + 3.0 * w4 * p2 * x0 + 3.0 * w4 * w4 * x1
    return r == 0.0 or x0 == 0.0


@kernel(_no_examples)
def _input(p, th3, th4, w3, w4, x0, x1, x2, x3, v1, v2):
    """:meth:`XYRRFlatness.input_abs`: ``(ax, ay, psi)`` and a zero-divisor flag."""
    l3, k4, lam, kap = p[0], p[1], p[2], p[3]
    (c4, s4, cD, sD, t, sec2, Om, mu, p2, mud, td, p3, A3, A4, A5, B3, B4, B5, bad) = _jet(
        p, th3, th4, w3, w4, x0, x1, x2, x3)
    # sixth_abs
    w4sq = w4 * w4
    q3dd0 = -lam * (sD * w4sq + cD * p2) / l3
    tdd0 = sec2 * (q3dd0 - p2 + 2.0 * t * Om * Om)
    mudd = x2 / kap + 2.0 * p2 * p2 + 2.0 * w4 * p3
    p4_0 = -(tdd0 * mu + 2.0 * td * mud + t * mudd)
    A6 = (-3.0 * p2 * p2 * x0 - 3.0 * w4 * p3 * x0 - 9.0 * w4 * p2 * x1
          - 3.0 * w4sq * x2 - w4 * B5)
    B6 = (p4_0 * x0 + 4.0 * p3 * x1 + 6.0 * p2 * x2 + 3.0 * w4 * x3
          - 3.0 * w4sq * p2 * x0 - w4sq * w4 * x1 + w4 * A5)
    psi = mu * x0 * sec2
    bad = bad or psi == 0.0 or l3 == 0.0
    beta = l3 * (c4 * v2 - s4 * v1 - B6) / psi
    alpha = ((k4 - lam * cD * cD) / kap * x0 + k4 * w4 * w4) / cD + l3 * w3 * w3
    c3, s3 = math.cos(th3), math.sin(th3)
    return alpha * c3 - beta * s3, alpha * s3 + beta * c3, psi, bad


@kernel(_no_examples)
def pfl_xy(p, q3, q4, xd, yd, q3d, q4d, ax, ay):
    """:meth:`XYRRModel.pfl_effort_xy`: ``(tau_x, tau_y)`` (N) and a zero-divisor flag."""
    h3, h4, l3, J3, J4 = p[4], p[5], p[0], p[6], p[7]
    th4 = q3 + q4
    w4 = q3d + q4d
    s3, c3, s4, c4 = math.sin(q3), math.cos(q3), math.sin(th4), math.cos(th4)
    c34, s34 = math.cos(q4), -math.sin(q4)
    bx4, by4 = -h4 * s4, h4 * c4
    bx3, by3 = -h3 * s3 + bx4, h3 * c3 + by4
    b34 = h4 * l3 * c34
    u33, u34, u44 = J3 + 2.0 * b34 + J4, b34 + J4, J4
    cx = -h3 * c3 * q3d * q3d - h4 * c4 * w4 * w4 + p[10] * xd
    cy = -h3 * s3 * q3d * q3d - h4 * s4 * w4 * w4 + p[11] * yd
    c3a = h4 * l3 * s34 * w4 * w4
    c4a = -h4 * l3 * s34 * q3d * q3d
    cu3 = c3a + c4a + p[12] * q3d
    cu4 = c4a + p[13] * q4d
    r3 = -(bx3 * ax + by3 * ay) - cu3
    r4 = -(bx4 * ax + by4 * ay) - cu4
    det = u33 * u44 - u34 * u34
    p3 = (u44 * r3 - u34 * r4) / det
    p4 = (u33 * r4 - u34 * r3) / det
    tx = p[8] * ax + bx3 * p3 + bx4 * p4 + cx
    ty = p[9] * ay + by3 * p3 + by4 * p4 + cy
    return tx, ty, det == 0.0


@kernel(_no_examples)
def clip_xy(tx, ty, lx, ly):
    """``FlatTracking._clip``: the base forces (N) within their bounds ``lx``, ``ly`` (0:
    none); ``(tx, ty, clipped)``."""
    clipped = False
    if lx > 0.0 and abs(tx) > lx:
        tx, clipped = math.copysign(lx, tx), True
    if ly > 0.0 and abs(ty) > ly:
        ty, clipped = math.copysign(ly, ty), True
    return tx, ty, clipped


def _examples():
    P, M = np.zeros((12, 14)), np.zeros((26, 12))
    return ((vec(OUT_SIZE), vec(20), P, M) + (0.0,) * 13 + (vec(0), vec(0),
                                                           dfl_workspace(P)),)


@kernel(_examples)
def dfl_track(out, p, P, M, x, y, q3, q4, xd, yd, q3d, q4d, x0, x1, x2, x3, s, grid_t,
              grid_th4, work):
    """The numeric part of one DFL tracking tick.

    Parameters
    ----------
    out : ndarray, shape (45,)
        Written: ``[0:12]`` the flat-output error ``E`` (``E[2 j + i] = e_i^(j)``),
        ``[12:24]`` its flow over one period, ``[24:28]`` the compensator state predicted
        for ``t + h`` (m/s^2 .. m/s^5), ``[28:32]`` the effort ``(tau_x, tau_y, 0, 0)``
        (N, clipped), ``[32:34]`` the mid-period base acceleration (m/s^2), ``[34:38]``
        and ``[38:42]`` the plan's joint position and velocity at ``s``, ``[42:44]`` the
        mid-period ``v`` (m/s^6), ``[44]`` psi.
    p : ndarray, shape (20,)
        :func:`dfl_parameters`.
    P : ndarray, shape (n, 14)
        The plan's polynomial matrix (``RestToRestPlan._P``).
    M : ndarray, shape (26, 12)
        Error flows to ``t + h/2``, ``t + h`` and the feedback of ``v`` at ``t + h/2``.
    x, y, q3, q4, xd, yd, q3d, q4d : float
        Measured joint state (m, rad; q4 relative).
    x0, x1, x2, x3 : float
        Compensator state at this tick.
    s : float
        Plan time (s).
    grid_t, grid_th4 : ndarray, shape (N,)
        The plan's angle anchor grid (N = 0: none).
    work : tuple of ndarray
        :func:`dfl_workspace` of ``P`` (overwritten).

    Returns
    -------
    tuple
        ``(err, status, clipped)``: the largest flat-output position error (m); status
        1 if a divisor was zero or a result is not finite (the caller must then run the
        reference), else 0; whether the effort was clipped.
    """
    h, sig, csign, T = p[14], p[15], p[16], p[17]
    # The plan at s, s + h/2, s + h as RestToRestPlan.flat_rows computes it: powers by
    # libm's pow, then the product by BLAS (np.dot calls the same dgemm as numpy's @).
    powers, D, Z, E, EE = work
    n = P.shape[0]
    for k in range(3):
        u = (s, s + 0.5 * h, s + h)[k] / T
        for j in range(n):      # (pow(u, 0) = 1 and pow(u, 1) = u exactly)
            powers[k, j] = 1.0 if j == 0 else (u if j == 1 else u ** float(j))
    np.dot(powers, P, D)
    bad = _forward(p, Z, x, y, q3, q3 + q4, xd, yd, q3d, q3d + q4d, x0, x1, x2, x3)
    for i in range(12):
        E[i] = D[0, i] - Z[i]
        out[i] = E[i]
    e0, e1 = abs(E[0]), abs(E[1])
    err = e1 if e1 > e0 else e0
    np.dot(M, E, EE)        # dgemv, as the reference's M @ E
    for i in range(12):
        Z[i] = D[1, i] - EE[i]
    v1 = D[1, 12] + EE[24]
    v2 = D[1, 13] + EE[25]
    (xm, ym, t3m, t4m, xdm, ydm, w3m, w4m, m0, m1, m2, m3, bad_i) = _inverse(p, Z, sig, csign)
    ax, ay, psi, bad_u = _input(p, t3m, t4m, w3m, w4m, m0, m1, m2, m3, v1, v2)
    tx, ty, bad_p = pfl_xy(p, t3m, t4m - t3m, xdm, ydm, w3m, w4m - w3m, ax, ay)
    for i in range(12):
        Z[i] = D[2, i] - EE[12 + i]
        out[12 + i] = EE[12 + i]
    bad_x = _xi_from_flat(Z, sig, out[24:28])
    # The plan's joint reference at s, th4 anchored to the grid (RestToRestPlan._th4_near).
    (xr, yr, th3r, th4r, xdr, ydr, w3r, w4r, _, _, _, _, bad_r) = _inverse(
        p, D[0, :12], sig, csign)
    th4c = th4r
    ng = grid_t.shape[0]
    if ng > 0:
        lo, hi = 0, ng
        while lo < hi:      # bisect_left
            mid = (lo + hi) // 2
            if grid_t[mid] < s:
                lo = mid + 1
            else:
                hi = mid
        k = min(max(lo, 0), ng - 1)
        th4c = th4r + _TWO_PI * np.rint((grid_th4[k] - th4r) / _TWO_PI)
    th3r = th3r + (th4c - th4r)
    tx, ty, clipped = clip_xy(tx, ty, p[18], p[19])
    out[28], out[29], out[30], out[31] = tx, ty, 0.0, 0.0
    out[32], out[33] = ax, ay
    out[34], out[35], out[36], out[37] = xr, yr, th3r, th4c - th3r
    out[38], out[39], out[40], out[41] = xdr, ydr, w3r, w4r - w3r
    out[42], out[43], out[44] = v1, v2, psi
    status = 1 if (bad or bad_i or bad_u or bad_p or bad_x or bad_r) else 0
    for i in range(OUT_SIZE):
        if not math.isfinite(out[i]):
            status = 1
    return err, status, clipped
