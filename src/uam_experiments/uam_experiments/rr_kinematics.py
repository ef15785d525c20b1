"""A planar 2R arm that carries the XYRR's links 3-4: the (RR)_a(RR)_u arm of the paper's Fig. 6.

The XYRR's prismatic pair (x, y) is replaced by two revolute joints whose arm reaches
(x, y); :func:`choose_rr_arm` picks a base and link lengths for a given path and
:func:`rr_inverse_kinematics` gives the joint angles along it. Angles in rad, lengths in m.
"""

from __future__ import annotations

import math

import numpy as np


def choose_rr_arm(points, margin_out=0.92, margin_in=0.35, min_reach=1.0):
    """Base and link lengths of a 2R arm reaching every point of ``points``.

    Equal links L1 = L2 = L reach the disc of radius 2 L. The base O is searched on a grid
    around the path for the smallest r_max = max |p - O| with r_min >= ``margin_in`` *
    max(r_max, ``min_reach``), so the elbow never folds and a path that hardly moves still
    gets an arm of a visible size; then 2 L = r_max / ``margin_out``. The whole path stays
    strictly inside the workspace, so one elbow branch is continuous along it.

    Parameters
    ----------
    points : array_like, shape (k, 2)
        The path to reach, m; rows with a NaN are ignored.
    margin_out, margin_in : float
        Largest distance as a fraction of the reach 2 L; smallest distance as a fraction
        of the largest.
    min_reach : float
        Smallest r_max the arm is sized for, m.

    Returns
    -------
    base : ndarray, shape (2,)
        O, m (rounded to 0.1 m when that keeps the constraints).
    l1, l2 : float
        Link lengths, m (equal, rounded up to 0.1 m).
    """
    p = np.asarray(points, dtype=float)
    p = p[np.isfinite(p).all(axis=1)]
    lo, hi = p.min(axis=0), p.max(axis=0)
    size = max(float(np.max(hi - lo)), 0.1)
    if len(p) > 2000:
        p = p[np.linspace(0, len(p) - 1, 2000).astype(int)]
    best = None
    for step_scale in (1.0, 2.0):
        gx = np.linspace(lo[0] - step_scale * size, hi[0] + step_scale * size, 61)
        gy = np.linspace(lo[1] - step_scale * size, hi[1] + step_scale * size, 61)
        for ox in gx:
            d = np.hypot(p[None, :, 0] - ox, p[None, :, 1] - gy[:, None])  # (61, k)
            r_min, r_max = d.min(axis=1), np.maximum(d.max(axis=1), min_reach)
            ok = (r_min > 0.0) & (r_min >= margin_in * r_max)
            if not ok.any():
                continue
            j = int(np.argmin(np.where(ok, r_max, np.inf)))
            if best is None or r_max[j] < best[0]:
                best = (float(r_max[j]), float(ox), float(gy[j]))
        if best is not None:
            break
    if best is None:  # degenerate path (a point): any base at a distance will do
        best = (size + 1.0, float(lo[0] - size - 1.0), float(lo[1]))
    r_max, ox, oy = best
    # A base rounded to 0.1 m reads well in a title, if it still meets the constraints.
    o = np.round(np.array([ox, oy]), 1)
    d = np.hypot(*(p - o).T)
    if d.min() <= 0.0 or d.min() < margin_in * max(d.max(), min_reach):
        o = np.array([ox, oy])
        d = np.hypot(*(p - o).T)
    length = math.ceil(10.0 * max(d.max(), min_reach) / (2.0 * margin_out)) / 10.0
    return o, length, length


def rr_inverse_kinematics(points, base, l1, l2, elbow=+1):
    """Joint angles of a planar 2R arm at ``base`` reaching ``points``.

    One branch for all points gives a continuous solution as long as the path stays
    strictly inside the workspace (as :func:`choose_rr_arm` makes it).

    Parameters
    ----------
    points : array_like, shape (k, 2)
        m.
    base : array_like, shape (2,)
        m.
    l1, l2 : float
        Link lengths, m.
    elbow : {+1, -1}
        Sign of the elbow angle.

    Returns
    -------
    ndarray, shape (k, 2)
        (th1 absolute, unwrapped; th2 relative to link 1), rad.
    """
    p = np.asarray(points, dtype=float) - np.asarray(base, dtype=float)
    r2 = np.sum(p * p, axis=1)
    c2 = np.clip((r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2), -1.0, 1.0)
    th2 = elbow * np.arccos(c2)
    th1 = np.arctan2(p[:, 1], p[:, 0]) - np.arctan2(l2 * np.sin(th2), l1 + l2 * np.cos(th2))
    return np.stack([np.unwrap(th1), th2], axis=1)


def rr_forward_kinematics(base, l1, l2, th):
    """Elbow and tip of a planar 2R arm at ``base``.

    Parameters
    ----------
    base : array_like, shape (2,)
        m.
    l1, l2 : float
        Link lengths, m.
    th : array_like, shape (k, 2)
        (th1 absolute, th2 relative to link 1), rad, as :func:`rr_inverse_kinematics`.

    Returns
    -------
    elbow, tip : ndarray, each shape (k, 2)
        m.
    """
    th = np.atleast_2d(np.asarray(th, dtype=float))
    th12 = th[:, 0] + th[:, 1]
    elbow = np.asarray(base, dtype=float) + l1 * np.stack([np.cos(th[:, 0]), np.sin(th[:, 0])],
                                                          axis=1)
    return elbow, elbow + l2 * np.stack([np.cos(th12), np.sin(th12)], axis=1)
