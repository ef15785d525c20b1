"""Generalized-momentum residual of De Luca and Mattone, sampled (no rclpy).

Continuous-time definition (one residual per joint, ``K = diag(k_i) > 0`` in 1/s)::

    r(t) = K ( p(t) - p(0) - int_0^t (tau + C^T(q, qdot) qdot - g(q) + r) ds ),
    p = M(q) qdot.

Because ``pdot = tau_applied + C^T qdot - g`` along the true motion (Lagrange,
``C^T qdot = dT/dq``), ``r' = K (tau_applied - tau - r)``: each residual is the
first-order low-pass filter, with its own gain, of the mismatch between the
effort the joint received and the effort ``tau`` the observer was told about.
Only the joint whose actuator misbehaves sees a residual (isolation by
structure), and no acceleration is measured.

Discretisation (what :meth:`MomentumObserver.update` does)
----------------------------------------------------------
Samples arrive at ``t_k``; ``tau_k`` is the effort command held (zero-order
hold) over ``[t_{k-1}, t_k]``. With ``D = t_k - t_{k-1}`` and
``beta = C^T qdot - g`` (minus the assumed friction), the increment of
``e(t) = p(t) - int_0^t (tau + beta) ds`` over the interval is::

    De_k = (p_k - p_{k-1}) - D tau_k - int_{t_{k-1}}^{t_k} beta ds

*exact* on the held ``tau`` (it is constant over the interval). The smooth
``beta`` is integrated with the quadratic through the last three samples
(3rd-order Adams-Moulton: weights ``(-1, 8, 5) D / 12`` for uniform
sampling, the exact weights of the quadratic for non-uniform ones), error
``~D^4 beta'''/24``; the first interval after a reset uses the trapezoidal
rule (error ``D^3 beta''/12``). ``beta`` is smooth within an interval but
its slope jumps at the samples when the command jumps (qddot jumps), which
the quadratic straddles: with a command that changes every sample both rules
leave ~1e-6 N (quadratic 2e-6, trapezoidal 1.3e-6, pr_full), while with
smooth commands at high speed (5-18 m/s, rad/s) the trapezoidal rule leaves
4e-5 to 2.6e-3 N and the quadratic 2e-7 to 4e-5 N (measured in
``tests/control/test_momentum_observer.py``): the quadratic has the better worst
case. Both are far below any useful threshold.
The residual equation is ``r' = K (e' - r)``; with ``e'`` constant over the
interval (exactly true when the fault effort is held, as here) its exact
solution is::

    r_k = a r_{k-1} + (1 - a) De_k / D,        a = exp(-K D)  (per joint).

So, with an exact model, ``r_k = a r_{k-1} + (1 - a) tau_f,k`` where
``tau_f,k = tau_applied,k - tau_k``: the exact discrete solution of
``r' = K (tau_f - r)`` for a held ``tau_f``. The ``int r`` term of the
continuous formula is integrated exactly instead of by a rule, and the
increments ``De`` are formed from differences of nearby momenta, so nothing
large is accumulated. The first sample (or :meth:`reset`) only sets
``p_0``; ``r`` starts at 0. Sampling times need not be uniform.

Noise: the residual reacts to momentum noise with gain ``~K`` (it is ``K``
times ``p`` minus a smoothed ``p``): velocity noise ``sigma_v`` gives residual
noise of about ``K |M_ii| sigma_v`` (std), position noise enters only through
``M(q)`` and ``C^T qdot`` and is much smaller. Measured numbers are in
``tests/control/test_momentum_observer.py``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["MomentumObserver", "DEFAULT_GAIN"]

#: Default residual gain, 1/s (time constant 20 ms): a fault torque reaches
#: half of its size in the residual in ln 2 / 50 = 14 ms.
DEFAULT_GAIN = 50.0


def _vector(field: str, value, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{field}: expected shape ({n},), got {arr.shape}")
    # One sum is cheaper than isfinite().all() at 1 kHz; only a non-finite sum (a NaN or
    # inf, or an overflow of huge finite values) needs the element-wise check.
    if not math.isfinite(arr.sum()) and not np.all(np.isfinite(arr)):
        raise ValueError(f"{field}: must be finite, got {arr.tolist()}")
    return arr


class MomentumObserver:
    """Sampled generalized-momentum residual.

    Parameters
    ----------
    model
        Controller-side model with ``n`` and ``momentum_terms(q, qdot) ->
        (M, C qdot, g, C^T qdot)`` (e.g.
        :func:`uam_control.models.closed_form.closed_form_model`), or at least
        ``inertia(q)`` and ``coriolis_transpose_times_qdot(q, qdot)`` (then
        ``g = 0`` and ``C qdot`` is taken from ``bias`` if present).
    gain : float or array_like, shape (n,)
        ``K`` per joint, 1/s, > 0. Default :data:`DEFAULT_GAIN`.
    friction : array_like, shape (n,), optional
        Viscous friction the observer assumes (its ``-B qdot`` is added to the
        momentum balance, integrated like ``C^T qdot``). Default none.
    quadratic : bool
        Integrate ``C^T qdot - g`` with the 3-sample quadratic rule (default);
        False: trapezoidal rule only (for comparison).

    Attributes
    ----------
    residual : ndarray, shape (n,)
        The last residual ``r_k`` (N or N m); zero before the first update.
    time : float or None
        Time of the last sample (s).
    """

    def __init__(self, model, gain=DEFAULT_GAIN, friction=None, quadratic=True):
        self.model = model
        self.quadratic = bool(quadratic)
        n = int(model.n)
        self.n = n
        k = np.broadcast_to(np.asarray(gain, dtype=float), (n,)).copy() \
            if np.ndim(gain) == 0 else np.asarray(gain, dtype=float)
        if k.shape != (n,) or not np.all(np.isfinite(k)) or np.any(k <= 0.0):
            raise ValueError(f"gain: expected a number or {n} finite numbers > 0 (1/s), "
                             f"got {gain!r}")
        self.gain = k
        if friction is None:
            self.friction = np.zeros(n)
        else:
            self.friction = _vector("friction", friction, n)
        self._terms = getattr(model, "momentum_terms", None)
        self.reset()

    # ---------------------------------------------------------------- state
    def reset(self, t: float | None = None, q=None, qdot=None) -> None:
        """Forget everything; if a state is given, make it the initial sample."""
        n = self.n
        self.residual = np.zeros(n)
        self.time: float | None = None
        self.momentum = np.zeros(n)
        self._beta = np.zeros(n)       # C^T qdot - g - B qdot at the last sample
        self._beta_prev = None         # ... and at the one before (None: not yet)
        self._dt_prev = 0.0            # interval between those two samples
        self.inertia = np.eye(n)       # M at the last sample
        self.coriolis = np.zeros(n)    # C qdot + g at the last sample
        self.samples = 0
        if t is not None:
            if q is None or qdot is None:
                raise ValueError("reset: q and qdot are required with t")
            self._first(float(t), _vector("q", q, n), _vector("qdot", qdot, n))

    @property
    def initialized(self) -> bool:
        """Whether an initial sample has been taken."""
        return self.time is not None

    def _evaluate(self, q, qdot):
        if self._terms is not None:
            M, c, g, ct = self._terms(q, qdot)
        else:
            M = np.asarray(self.model.inertia(q), dtype=float)
            ct = np.asarray(self.model.coriolis_transpose_times_qdot(q, qdot), dtype=float)
            g = np.zeros(self.n)
            bias = getattr(self.model, "bias", None)
            c = np.asarray(bias(q, qdot), dtype=float) if bias is not None else np.zeros(self.n)
        return M, c, g, ct

    def _first(self, t, q, qdot):
        M, c, g, ct = self._evaluate(q, qdot)
        self.inertia, self.coriolis = M, c + g
        self.momentum = M @ qdot
        self._beta = ct - g - self.friction * qdot
        self._beta_prev = None
        self.residual = np.zeros(self.n)
        self.time = t
        self.samples = 1

    def update(self, t: float, q, qdot, tau) -> np.ndarray:
        """Take the sample at ``t`` and return the residual ``r`` (copy).

        Parameters
        ----------
        t : float
            Sample time, s; must increase.
        q, qdot : array_like, shape (n,)
            Measured joint positions and velocities at ``t``.
        tau : array_like, shape (n,)
            The effort command that was held over ``[t_prev, t]`` (what the
            controller sent, not what the actuator delivered; 0 on passive
            joints). Ignored at the first sample.

        Returns
        -------
        ndarray, shape (n,)
            N or N m per joint.

        Raises
        ------
        ValueError
            Naming ``t``, ``q``, ``qdot`` or ``tau`` (bad shape, not finite,
            time not increasing); the observer is then unchanged.
        """
        n = self.n
        if not isinstance(t, (int, float, np.floating)) or not math.isfinite(t):
            raise ValueError(f"t: must be a finite time in s, got {t!r}")
        t = float(t)
        q = _vector("q", q, n)
        qdot = _vector("qdot", qdot, n)
        tau = _vector("tau", tau, n)
        if self.time is None:
            self._first(t, q, qdot)
            return self.residual.copy()
        dt = t - self.time
        if not dt > 0.0:
            raise ValueError(f"t: must increase, got {t} after {self.time}")
        M, c, g, ct = self._evaluate(q, qdot)
        p = M @ qdot
        beta = ct - g - self.friction * qdot
        if self._beta_prev is None or not self.quadratic:
            integral = 0.5 * dt * (self._beta + beta)      # trapezoidal
        else:                          # quadratic through t_{k-2}, t_{k-1}, t_k
            h1 = self._dt_prev
            w0 = -dt ** 3 / (6.0 * h1 * (h1 + dt))
            w2 = dt * (2.0 * dt + 3.0 * h1) / (6.0 * (h1 + dt))
            integral = w0 * self._beta_prev + (dt - w0 - w2) * self._beta + w2 * beta
        de = (p - self.momentum) - dt * tau - integral
        a = np.exp(-self.gain * dt)
        self.residual = a * self.residual + (1.0 - a) * (de / dt)
        self.momentum = p
        self._beta_prev, self._beta, self._dt_prev = self._beta, beta, dt
        self.inertia, self.coriolis = M, c + g
        self.time = t
        self.samples += 1
        return self.residual.copy()

    def filter_factor(self, dt: float) -> np.ndarray:
        """``a = exp(-K dt)`` per joint: ``r_k = a r_{k-1} + (1 - a) tau_f``."""
        return np.exp(-self.gain * float(dt))
