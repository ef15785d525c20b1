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

from uam_control.kernels.jit import as_carray
from uam_control.kernels.observer_kernels import first_nonfinite, momentum_step

__all__ = ["MomentumObserver", "DEFAULT_GAIN"]

#: Default residual gain, 1/s (time constant 20 ms): a fault torque reaches
#: half of its size in the residual in ln 2 / 50 = 14 ms.
DEFAULT_GAIN = 50.0

#: The inputs :meth:`MomentumObserver.update` checks, in the order it names them.
_FIELDS = ("q", "qdot", "tau")


def _vector(field: str, value, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{field}: expected shape ({n},), got {arr.shape}")
    # One sum is cheaper than isfinite().all() at 1 kHz; only a non-finite sum (a NaN or
    # inf, or an overflow of huge finite values) needs the element-wise check.
    if not math.isfinite(arr.sum()) and not np.all(np.isfinite(arr)):
        raise ValueError(f"{field}: must be finite, got {arr.tolist()}")
    return arr


def _shaped(field: str, value, n: int) -> np.ndarray:
    """``value`` as a writable C-contiguous float64 array of shape (n,) (what the kernels
    are compiled for), or ValueError naming ``field``; finiteness is checked by a kernel."""
    arr = as_carray(value)
    if arr.shape != (n,):
        raise ValueError(f"{field}: expected shape ({n},), got {arr.shape}")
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
    compiled : bool
        Run a sample's arithmetic in the numba kernels of
        :mod:`uam_control.kernels.observer_kernels` (default); False: in their Python
        reference functions (same results to rounding, much slower; for tests).

    Attributes
    ----------
    residual : ndarray, shape (n,)
        The last residual ``r_k`` (N or N m); zero before the first update.
    time : float or None
        Time of the last sample (s).
    """

    def __init__(self, model, gain=DEFAULT_GAIN, friction=None, quadratic=True,
                 compiled=True):
        self.model = model
        self.quadratic = bool(quadratic)
        self.compiled = bool(compiled)
        self._first_nonfinite = first_nonfinite if compiled else first_nonfinite.py_func
        self._step = momentum_step if compiled else momentum_step.py_func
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
        # (friction, gain) in one array, one argument of the step kernel instead of two;
        # the attributes are its rows, so that changing them in place still counts
        self._params = np.array([self.friction, self.gain], dtype=float)
        self.friction, self.gain = self._params
        self._terms = getattr(model, "momentum_terms", None)
        self.reset()

    # ---------------------------------------------------------------- state
    def reset(self, t: float | None = None, q=None, qdot=None) -> None:
        """Forget everything; if a state is given, make it the initial sample."""
        n = self.n
        self.residual = np.zeros(n)
        self.time: float | None = None
        self.momentum = np.zeros(n)
        # rows: C^T qdot - g - B qdot at the last sample and at the one before
        self._betas = np.zeros((2, n))
        self._two_samples = False      # the row of the one before is set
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
        # The kernel is compiled for writable C float64 arrays (the models return those).
        return as_carray(M), as_carray(c), as_carray(g), as_carray(ct)

    def _first(self, t, q, qdot):
        M, c, g, ct = self._evaluate(q, qdot)
        self.inertia, self.coriolis = M, c + g
        self.momentum = M @ qdot
        self._betas[0] = ct - g - self.friction * qdot
        self._two_samples = False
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
        try:
            q = _shaped("q", q, n)
            qdot = _shaped("qdot", qdot, n)
            tau = _shaped("tau", tau, n)
        except ValueError:
            # the error the field-by-field check names: shape, then finite, in field order
            for field, value in zip(_FIELDS, (q, qdot, tau)):
                _vector(field, value, n)
            raise
        bad = self._first_nonfinite(q, qdot, tau)
        if bad >= 0:
            field, arr = _FIELDS[bad], (q, qdot, tau)[bad]
            raise ValueError(f"{field}: must be finite, got {arr.tolist()}")
        if self.time is None:
            self._first(t, q, qdot)
            return self.residual.copy()
        dt = t - self.time
        if not dt > 0.0:
            raise ValueError(f"t: must increase, got {t} after {self.time}")
        M, c, g, ct = self._evaluate(q, qdot)
        out = np.empty((3, n))         # fresh arrays: a caller may hold the last ones
        self._step(dt, self._dt_prev, self._two_samples and self.quadratic, M, qdot, tau,
                   c, g, ct, self._params, self._betas, self.momentum, self.residual, out)
        self.momentum, self.residual, self.coriolis = out
        self._two_samples, self._dt_prev = True, dt
        self.inertia = M
        self.time = t
        self.samples += 1
        return self.residual.copy()

    def filter_factor(self, dt: float) -> np.ndarray:
        """``a = exp(-K dt)`` per joint: ``r_k = a r_{k-1} + (1 - a) tau_f``."""
        return np.exp(-self.gain * float(dt))
