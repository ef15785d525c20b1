"""Energy-based swing-up of the Pendubot and the Acrobot with collocated PFL (no rclpy).

Issue 16's swing-up: from hanging at rest, ``q = (0, 0)``, pump the arm's energy up to
that of the upright ``(pi, 0)`` while keeping the driven joint near its upright value, so
that the arm comes close to the upright, where :class:`~uam_control.laws.gravity.
lqr_balance.LQRBalance` catches it (the switch is another module's decision).

Energy and passivity
--------------------
With the model of :mod:`uam_control.models.rr_model`, the energy is
``E = 1/2 q'^T M(q) q' + V(q)``; the target is ``E_r = V(pi, 0) + energy_offset``
(the upright at rest; ``energy_offset`` is 0 by default). The arm is passive from the
torque to the velocity: with one motor on joint ``a`` and no friction,

    dE/dt = q_a' tau_a,                                                        (1)

so energy enters only through the driven joint (friction subtracts ``q'^T diag(b) q'``).

Collocated PFL
--------------
With ``u`` the passive joint, ``M_bar = M_aa - M_au^2 / M_uu > 0`` and ``h_bar = h_a -
M_au h_u / M_uu`` (``h`` the bias: Coriolis, gravity, friction), the effort

    tau_a = M_bar v + h_bar                                                    (2)

makes ``q_a'' = v`` exactly (:func:`~uam_control.laws.pfl.pfl.pfl_effort`). The laws below
choose the new input ``v`` (``ControlOutput.acceleration``); ``tau_a`` is then clipped to
the motor limit, and while clipped ``q_a'' != v``.

Law "lyapunov" (Fantoni, Lozano and Spong 2000; the Pendubot's default)
-----------------------------------------------------------------------
With ``e_a = q_a - q_a*`` (``q_a* = pi`` for the Pendubot's shoulder, ``0`` for the
Acrobot's elbow), ``phi(E~) = E_b tanh(E~ / E_b)``, ``E~ = E - E_r``, take

    W = E_b^2 ln cosh(E~ / E_b) + 1/2 k_D q_a'^2 + k_P (1 - cos e_a)            (3)

By (1), ``W' = q_a' (phi tau_a + k_D q_a'' + k_P sin e_a)``, and with (2)

    v = -(k_V q_a' + k_P sin e_a + phi h_bar) / (k_D + phi M_bar)              (4)

gives ``W' = -k_V q_a'^2 <= 0``. The paper's ``1/2 E~^2`` is the limit ``E_b -> inf`` of
the first term of (3); the ``tanh`` bounds ``|phi| < E_b``, so the denominator of (4) stays
positive as soon as ``k_D > E_b max_q M_bar`` (checked at construction), whatever the
energy error, while keeping ``k_D`` close to that bound keeps the pumping gain high at the
start, where ``E~ = -2 E_r``. LaSalle, as in Fantoni et al.: on the largest invariant set
in ``{W' = 0}``, ``q_a' = 0``, so ``q_a`` and (by (1)) ``E`` are constant, and (4) with
``v = 0`` gives ``k_P sin e_a + phi h_bar = 0`` along the passive motion. Either
``phi = 0`` and ``sin e_a = 0``: ``E = E_r`` with the driven link at ``q_a*``, the passive
link on the homoclinic orbit of the upright (the target), or at ``q_a* + pi``, the top
of the well; or ``h_bar`` stays constant, which leaves equilibria. The argument assumes
(2) is not clipped; the gains are chosen, and the tests check, so that the arm ends on
the target. The ``1 - cos`` well (instead of the paper's ``1/2 e_a^2``) is smooth and
2 pi-periodic, so the wrap of ``e_a`` at +-pi creates no jump.

Law "spong" (Spong 1995, 1996; the Acrobot's default)
-----------------------------------------------------
The PD-plus-energy-pumping outer loop

    v = -k_p wrap(e_a) - k_d q_a' + k_e S tanh(E~ q_u' / S)                     (5)

with ``ubar = E~ q_u'`` smoothly saturated at ``S``: Spong's (1995) PD outer loop on the
driven joint with the energy-based ``ubar`` of Spong (1996). It is not a Lyapunov design
but a heuristic: the PD holds the driven joint near ``q_a*`` (the Acrobot straight, so
that the arm swings like one pendulum), and the driven joint is accelerated in
proportion to the passive velocity weighted by the energy error, so that energy flows in
through (1) while ``E < E_r``, the pumping fades as ``E -> E_r`` and reverses above. On
``E~ = 0, q_a = q_a*`` the arm is on the homoclinic orbit of the upright. Law (4) on the
Acrobot (Xin and Kaneda 2007) pumped too slowly here to be caught reliably in 10 s.

Start from rest
---------------
At the hanging rest every term of (4), and of (5) on the Acrobot, vanishes (``q' = 0``,
``h_bar = 0``, ``sin e_a = 0``, ``e_a = 0``), so the law alone would never leave it.
While the energy is within ``kick_energy`` of the hanging rest, ``V(0, 0)``, i.e. the arm
hangs essentially still, the law commands the constant ``v = kick_acceleration``
instead; a few milliseconds later the energy is past that band and (4) or (5) takes
over (the hanging rest is unstable under both, so the kick need not be large). The rule
depends on the state only: the law is deterministic and stateless.

References
----------
M. W. Spong, "The swing up control problem for the Acrobot," IEEE Control Systems
Magazine 15(1), 49-55, 1995. M. W. Spong, "Energy based control of a class of
underactuated mechanical systems," Proc. 13th IFAC World Congress, 431-435, 1996.
I. Fantoni, R. Lozano, M. W. Spong, "Energy based control of the Pendubot," IEEE Trans.
Automatic Control 45(4), 725-729, 2000. X. Xin, M. Kaneda, "Analysis of the energy-based
swing-up control of the Acrobot," Int. J. Robust Nonlinear Control 17(16), 1503-1524,
2007 (the Lyapunov law (4) on the Acrobot).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uam_common.angles import wrap_angle
from uam_control.laws.control_law import ControlOutput
from uam_control.laws.pfl.pfl import pfl_effort

__all__ = ["EnergySwingUpGains", "EnergySwingUp", "LAWS"]

#: The outer loops the law knows: (4) and (5) of the module docstring.
LAWS = ("lyapunov", "spong")

# Samples of q2 over one turn for max_q M_bar (M depends on q2 only). M_bar is smooth, so
# the sampled maximum misses the true one by O(spacing^2), about 1e-6 of it here.
_Q2_SAMPLES = np.linspace(-math.pi, math.pi, 4001)



@dataclass(frozen=True)
class EnergySwingUpGains:
    """Settings of :class:`EnergySwingUp` (angles in rad, energies in J).

    The field defaults are the Pendubot's (``for_robot(0)``) plus the Acrobot's gains of
    law (5); take :meth:`for_robot` for either robot (the kick differs too).

    Parameters
    ----------
    law : {"lyapunov", "spong"}
        The outer loop: (4) (Fantoni et al. 2000) or (5) (Spong 1995, 1996).
    lyapunov_kd : float
        ``k_D`` of (3)-(4), J^2 s^2 (> ``energy_band * max_q M_bar``, checked by the law).
    lyapunov_kp : float
        ``k_P`` of (3)-(4), J^2 (>= 0): depth of the well ``1 - cos e_a``.
    lyapunov_kv : float
        ``k_V`` of (4), J^2 s (> 0): ``W' = -k_V q_a'^2``.
    energy_band : float
        ``E_b`` of (3)-(4), J (> 0): the energy error at which the energy term saturates.
    pd_kp : float
        ``k_p`` of (5), 1/s^2 (>= 0).
    pd_kd : float
        ``k_d`` of (5), 1/s (>= 0).
    pump_gain : float
        ``k_e`` of (5), 1/(J s) (> 0).
    pump_saturation : float
        ``S`` of (5), J rad/s (> 0): ``ubar = E~ q_u'`` is saturated at ``+-S``.
    energy_offset : float
        J, added to the upright energy ``V(pi, 0)`` to make the target ``E_r``.
    kick_acceleration : float
        rad/s^2, the driven joint's acceleration commanded near the hanging rest (!= 0).
    kick_energy : float
        J (> 0): the kick acts while ``E - V(0, 0) < kick_energy``.
    """

    law: str = "lyapunov"
    lyapunov_kd: float = 0.08
    lyapunov_kp: float = 1.7
    lyapunov_kv: float = 0.3
    energy_band: float = 1.1
    pd_kp: float = 120.0
    pd_kd: float = 13.0
    pump_gain: float = 175.0
    pump_saturation: float = 14.5
    energy_offset: float = 0.0
    kick_acceleration: float = -20.0
    kick_energy: float = 1e-3

    def __post_init__(self):
        if self.law not in LAWS:
            raise ValueError(f"EnergySwingUpGains.law must be one of {LAWS}, got {self.law!r}")
        for name in ("lyapunov_kd", "lyapunov_kp", "lyapunov_kv", "energy_band", "pd_kp",
                     "pd_kd", "pump_gain", "pump_saturation", "energy_offset",
                     "kick_acceleration", "kick_energy"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise ValueError(f"EnergySwingUpGains.{name} must be finite, got {value}")
            object.__setattr__(self, name, value)
        for name in ("lyapunov_kv", "energy_band", "pump_gain", "pump_saturation",
                     "kick_energy"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"EnergySwingUpGains.{name} must be > 0")
        for name in ("lyapunov_kd", "lyapunov_kp", "pd_kp", "pd_kd"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"EnergySwingUpGains.{name} must be >= 0")
        if self.kick_acceleration == 0.0:
            raise ValueError("EnergySwingUpGains.kick_acceleration must be != 0 (the arm "
                             "would stay at the hanging rest)")

    @classmethod
    def for_robot(cls, actuated: int) -> "EnergySwingUpGains":
        """Defaults tuned on the leaderboard model (config/robots/*.yaml) under 6 N m.

        ``actuated = 0`` (Pendubot): law (4); ``actuated = 1`` (Acrobot): law (5). From
        the hanging rest, with the LQR catch of tests/control/test_energy_swingup.py, the
        leaderboard's swing-up times are 2.4 s and 1.4 s.
        """
        if int(actuated) == 0:
            return cls(law="lyapunov", lyapunov_kd=0.08, lyapunov_kp=1.7, lyapunov_kv=0.3,
                       energy_band=1.1, kick_acceleration=-20.0, kick_energy=1e-3)
        if int(actuated) == 1:
            return cls(law="spong", pd_kp=120.0, pd_kd=13.0, pump_gain=175.0,
                       pump_saturation=14.5, kick_acceleration=30.0, kick_energy=1e-3)
        raise ValueError(f"actuated must be 0 (Pendubot) or 1 (Acrobot), got {actuated}")


def _max_reduced_inertia(model, actuated: int) -> float:
    """``max_q M_bar(q)``, kg m^2, sampled over q2 (M does not depend on q1)."""
    a, u = actuated, 1 - actuated
    best = 0.0
    for q2 in _Q2_SAMPLES:
        M = model.inertia((0.0, float(q2)))
        best = max(best, M[a, a] - M[a, u] * M[a, u] / M[u, u])
    return float(best)


class EnergySwingUp:
    """Energy pumping on the one motor of a two-link arm through collocated PFL (a
    ``ControlLaw``).

    Parameters
    ----------
    model : RRModel
        ``inertia(q)`` (2, 2), ``bias(q, qdot)`` (2,), ``energy``, ``potential_energy``.
    actuated : {0, 1}
        The driven joint: 0 for the Pendubot (shoulder), 1 for the Acrobot (elbow).
    effort_limit : float
        N m (> 0): the motor's bound; the effort is clipped to it.
    gains : EnergySwingUpGains, optional
        Default :meth:`EnergySwingUpGains.for_robot` of ``actuated``.

    Raises
    ------
    ValueError
        For a bad ``actuated`` or limit, or a Lyapunov ``k_D`` at or below
        ``energy_band * max_q M_bar``, where the denominator of (4) can vanish.
    """

    name = "energy_swingup"

    def __init__(self, model, actuated: int, effort_limit: float, gains=None):
        if int(actuated) not in (0, 1):
            raise ValueError(f"actuated must be 0 or 1, got {actuated}")
        limit = float(effort_limit)
        if not math.isfinite(limit) or limit <= 0.0:
            raise ValueError(f"effort_limit must be finite and > 0, got {effort_limit}")
        self.model = model
        self.actuated, self.passive = int(actuated), 1 - int(actuated)
        self.effort_limit = limit
        self.gains = EnergySwingUpGains.for_robot(self.actuated) if gains is None else gains
        #: rad: the driven joint's upright value (shoulder pi, elbow 0).
        self.target_angle = math.pi if self.actuated == 0 else 0.0
        #: J: the energy of the upright at rest plus the offset, ``E_r``.
        self.target_energy = (float(model.potential_energy((math.pi, 0.0)))
                              + self.gains.energy_offset)
        #: J: the energy of the hanging rest, the bottom of the kick band.
        self.rest_energy = float(model.potential_energy((0.0, 0.0)))
        #: kg m^2: ``max_q M_bar``, which bounds the denominator of (4) from below.
        self.max_reduced_inertia = _max_reduced_inertia(model, self.actuated)
        if self.gains.law == "lyapunov":
            bound = self.gains.energy_band * self.max_reduced_inertia
            if self.gains.lyapunov_kd <= bound:
                raise ValueError(f"lyapunov_kd = {self.gains.lyapunov_kd} must exceed "
                                 f"energy_band * max M_bar = {bound:.6g} J^2 s^2, or the "
                                 "denominator of the law can vanish")

    # ------------------------------------------------------------------ pieces
    def reduced_dynamics(self, q, qdot):
        """``(M_bar, h_bar)`` of (2): kg m^2 and N m, floats."""
        M = self.model.inertia(q)
        h = self.model.bias(q, qdot)
        a, u = self.actuated, self.passive
        return (float(M[a, a] - M[a, u] * M[a, u] / M[u, u]),
                float(h[a] - M[a, u] * h[u] / M[u, u]))

    def energy_error(self, q, qdot) -> float:
        """``E~ = E - E_r`` (J)."""
        return float(self.model.energy(q, qdot)) - self.target_energy

    def lyapunov_function(self, q, qdot) -> float:
        """``W`` of (3), J^2 (the Lyapunov law's; it is defined for either law's gains)."""
        g = self.gains
        e_tilde = self.energy_error(q, qdot)
        e_a = float(q[self.actuated]) - self.target_angle
        # ln cosh x = |x| + log1p(exp(-2|x|)) - ln 2, without overflow for large |x|.
        x = abs(e_tilde) / g.energy_band
        log_cosh = x + math.log1p(math.exp(-2.0 * x)) - math.log(2.0)
        return (g.energy_band ** 2 * log_cosh + 0.5 * g.lyapunov_kd
                * float(qdot[self.actuated]) ** 2 + g.lyapunov_kp * (1.0 - math.cos(e_a)))

    def in_kick_band(self, q, qdot) -> bool:
        """Whether the arm hangs essentially at rest, where the law kicks."""
        return float(self.model.energy(q, qdot)) - self.rest_energy < self.gains.kick_energy

    def outer_loop(self, q, qdot) -> float:
        """The PFL input ``v`` (rad/s^2) of (4) or (5), before the kick and the clip."""
        g = self.gains
        a, u = self.actuated, self.passive
        e_tilde = self.energy_error(q, qdot)
        e_a = float(q[a]) - self.target_angle
        if g.law == "lyapunov":
            m_bar, h_bar = self.reduced_dynamics(q, qdot)
            phi = g.energy_band * math.tanh(e_tilde / g.energy_band)
            # > 0 by the construction check: |phi| < E_b and M_bar <= max M_bar.
            denominator = g.lyapunov_kd + phi * m_bar
            return -(g.lyapunov_kv * float(qdot[a]) + g.lyapunov_kp * math.sin(e_a)
                     + phi * h_bar) / denominator
        pump = g.pump_saturation * math.tanh(e_tilde * float(qdot[u]) / g.pump_saturation)
        return -g.pd_kp * wrap_angle(e_a) - g.pd_kd * float(qdot[a]) + g.pump_gain * pump

    # ------------------------------------------------------------------ the law
    def update(self, time: float, q, qdot) -> ControlOutput:
        """Effort for the state ``(q, qdot)`` (rad, rad/s, shapes (2,)) at ``time`` (s).

        Returns
        -------
        ControlOutput
            ``effort`` (2,) N m, 0.0 exactly on the passive joint and within
            ``+-effort_limit`` on the driven one; ``acceleration`` (1,) rad/s^2, the PFL
            input ``v`` (realised only while the effort is not clipped);
            ``reference_position`` (2,) the driven joint's ``q_a*`` (NaN on the passive
            one), ``reference_velocity`` (2,) 0 there; ``phase`` ``"swingup"``; ``extras``
            with ``energy_error`` (J), ``lyapunov`` (J^2), ``kick`` and ``clipped``.
        """
        a = self.actuated
        reference_position = np.full(2, np.nan)
        reference_position[a] = self.target_angle
        reference_velocity = np.full(2, np.nan)
        reference_velocity[a] = 0.0
        q = np.asarray(q, dtype=float).reshape(-1)
        qdot = np.asarray(qdot, dtype=float).reshape(-1)
        if q.shape != (2,) or qdot.shape != (2,):
            raise ValueError(f"q and qdot must have shape (2,), got {q.shape}, {qdot.shape}")

        def output(effort, v, note, extras):
            return ControlOutput(effort=effort, acceleration=np.array([v]),
                                 reference_position=reference_position,
                                 reference_velocity=reference_velocity, phase="swingup",
                                 done=False, note=note, extras=extras)

        invalid = {"energy_error": math.nan, "lyapunov": math.nan, "kick": False,
                   "clipped": False}
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qdot))):
            return output(np.zeros(2), 0.0, "invalid state (non-finite): zero effort",
                          invalid)

        kick = self.in_kick_band(q, qdot)
        v = self.gains.kick_acceleration if kick else self.outer_loop(q, qdot)
        effort = pfl_effort(self.model.inertia(q), self.model.bias(q, qdot), [a],
                            [self.passive], [v])
        tau = float(effort[a])
        if not math.isfinite(tau):
            return output(np.zeros(2), 0.0, "non-finite PFL effort: zero effort", invalid)
        clipped = abs(tau) > self.effort_limit
        effort = np.zeros(2)
        effort[a] = max(-self.effort_limit, min(self.effort_limit, tau))
        note = "kick from the hanging rest" if kick else ""
        extras = {"energy_error": self.energy_error(q, qdot),
                  "lyapunov": self.lyapunov_function(q, qdot), "kick": kick,
                  "clipped": clipped}
        return output(effort, float(v), note, extras)
