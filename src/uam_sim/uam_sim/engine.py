"""MuJoCo simulation engine of one planar robot (no rclpy).

:class:`SimEngine` owns a ``mujoco.MjModel`` built by
:func:`uam_sim.mjcf.build_mjcf` and its ``mujoco.MjData``, and advances it
with the effort command held constant over each physics step (zero-order
hold). It knows nothing about ROS: ``sim_node`` validates messages (see
:mod:`uam_sim.effort_command`), passes time in and publishes what the engine
reports.

Per-joint vectors are ndarray of shape (n,), ordered as
``spec.joint_names``; units m / rad for positions, m/s / rad/s for
velocities, N / N m for efforts, s for time.

Effort pipeline at the start of every physics step ``t_k``::

    command (set_command, clipped, 0 on passive)  -- or the brake law
    -> actuator faults (uam_sim.actuator_faults)  -> applied_effort -> MuJoCo ctrl

``applied_effort`` is always the effort held over the step that starts at the
current ``time``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers

import mujoco
import numpy as np

from uam_sim.actuator_faults import FAULT_KINDS, ActuatorFault, apply_faults, pending
from uam_sim.mjcf import build_mjcf, resolve_overrides
from uam_common.robot_spec import RobotSpec

def _vector(field: str, value, n: int) -> np.ndarray:
    """``value`` as a finite float array of shape (n,), or ValueError naming ``field``."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{field}: expected {n} numbers, got {value!r}") from None
    if arr.shape != (n,):
        raise ValueError(f"{field}: expected shape ({n},), got {arr.shape}")
    if math.isfinite(arr.sum()):
        return arr  # (one sum instead of an element-wise check: the 1 kHz path)
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ValueError(f"{field}[{bad[0]}]: must be finite, got {arr[bad[0]]!r}")
    return arr


def _real(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


class SimEngine:
    """MuJoCo model and state of one robot, stepped with held efforts.

    Parameters
    ----------
    spec : RobotSpec
        The robot.
    physics_dt : float
        Physics step in s (default 1 ms).
    friction : array_like, shape (n,), optional
        Viscous friction b_i replacing ``spec.viscous_friction``.
    effort_limit : array_like, shape (n,), optional
        Actuator bounds replacing ``spec.effort_limit`` (0 on passive joints).

    Raises
    ------
    ValueError
        Naming ``physics_dt``, ``friction`` or ``effort_limit``.

    Notes
    -----
    The state starts at q = 0, qdot = 0, time = 0 with a zero command.
    ``time`` is kept as ``t0 + k * physics_dt`` (``t0`` set by :meth:`reset`)
    rather than summed step by step, so fault onsets land on the right step.
    """

    def __init__(self, spec: RobotSpec, physics_dt: float = 1e-3, friction=None,
                 effort_limit=None):
        self._spec = spec
        n = spec.n
        self._friction, self._limit = resolve_overrides(spec, friction, effort_limit)
        xml = build_mjcf(spec, self._friction, self._limit, physics_dt)
        self._model = mujoco.MjModel.from_xml_string(xml)
        self._data = mujoco.MjData(self._model)
        self._dt = float(physics_dt)
        # build_mjcf puts joints, qpos and dofs in spec order; check rather than trust.
        for i, name in enumerate(spec.joint_names):
            jid = mujoco.mj_name2id(self._model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid != i or self._model.jnt_qposadr[jid] != i or self._model.jnt_dofadr[jid] != i:
                raise RuntimeError(f"MJCF joint order differs from spec at '{name}'")
        self._act_joint = np.array([int(self._model.actuator_trnid[k, 0])
                                    for k in range(self._model.nu)], dtype=np.intp)
        if not np.array_equal(self._act_joint, spec.actuated_indices):
            raise RuntimeError("MJCF actuators differ from the spec's actuated joints")
        # Cached views into MjData (its buffers never move): attribute access
        # in the pybind layer builds a new array each time.
        self._qpos = self._data.qpos
        self._qvel = self._data.qvel
        self._ctrl = self._data.ctrl
        self._command = np.zeros(n)
        self._applied = np.zeros(n)
        self._scratch = np.zeros(n)
        self._brake: float | None = None
        self._faults: list[ActuatorFault] = []
        self._t0 = 0.0
        self._k = 0
        # A step counts as at an onset if it starts within this of it.
        self._tol = 1e-6 * self._dt
        self._per_step = False  # whether applied efforts must be recomputed every step
        mujoco.mj_forward(self._model, self._data)
        self._refresh()

    # ------------------------------------------------------------------ state
    @property
    def spec(self) -> RobotSpec:
        """The robot."""
        return self._spec

    @property
    def model(self) -> mujoco.MjModel:
        """The MuJoCo model (read it; changing it bypasses the engine)."""
        return self._model

    @property
    def data(self) -> mujoco.MjData:
        """The MuJoCo data (read it; changing it bypasses the engine)."""
        return self._data

    @property
    def physics_dt(self) -> float:
        """Physics step, s."""
        return self._dt

    @property
    def time(self) -> float:
        """Simulation time, s."""
        return self._data.time

    @property
    def step_count(self) -> int:
        """Steps taken since the last :meth:`reset`."""
        return self._k

    @property
    def q(self) -> np.ndarray:
        """Joint positions (n,), m or rad (hinges relative to the parent body)."""
        return self._qpos.copy()

    @property
    def qdot(self) -> np.ndarray:
        """Joint velocities (n,), m/s or rad/s."""
        return self._qvel.copy()

    @property
    def command(self) -> np.ndarray:
        """The held command (n,) after clipping, N or N m (0 on passive joints)."""
        return self._command.copy()

    @property
    def applied_effort(self) -> np.ndarray:
        """Effort (n,) applied over the step starting at ``time``, N or N m.

        After the command or brake law and the faults; 0 on passive joints.
        """
        return self._applied.copy()

    @property
    def effort_limit(self) -> np.ndarray:
        """Actuator bounds (n,), N or N m (0 on passive joints)."""
        return self._limit.copy()

    @property
    def friction(self) -> np.ndarray:
        """Viscous friction b (n,), N s/m or N m s/rad."""
        return self._friction.copy()

    @property
    def brake_damping(self) -> float | None:
        """The active brake gain (N s/m or N m s/rad), or None."""
        return self._brake

    @property
    def faults(self) -> list[ActuatorFault]:
        """Injected faults (pending and active), in injection order."""
        return list(self._faults)

    def kinetic_energy(self) -> float:
        """Kinetic energy 1/2 qdot^T M(q) qdot of the current state, J."""
        mujoco.mj_forward(self._model, self._data)
        return 0.5 * float(np.dot(self._qvel, self._mulM(self._qvel)))

    def _mulM(self, v: np.ndarray) -> np.ndarray:
        res = np.zeros(self._spec.n)
        mujoco.mj_mulM(self._model, self._data, res, v)
        return res

    # ---------------------------------------------------------------- control
    def reset(self, q, qdot=None, time: float = 0.0) -> None:
        """Set the state and the clock; the command is set to zero.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint positions, m or rad; slides within their limits.
        qdot : array_like, shape (n,), optional
            Joint velocities (default zero).
        time : float
            New simulation time, s.

        Raises
        ------
        ValueError
            Naming ``q``, ``qdot`` or ``time`` (wrong length, not finite,
            slide outside its range); nothing is changed then.

        Notes
        -----
        Faults and the brake are kept (they model hardware and the watchdog;
        see :meth:`clear_faults` and :meth:`brake`). A fault that has struck
        stays active (its onset becomes at most the new ``time``), a pending
        one keeps its onset. A stuck actuator keeps its stuck effort; every
        other applied effort restarts from zero.
        """
        n = self._spec.n
        q = _vector("q", q, n)
        qdot = np.zeros(n) if qdot is None else _vector("qdot", qdot, n)
        if not _real(time) or not math.isfinite(time):
            raise ValueError(f"time: must be a finite number of seconds, got {time!r}")
        for i, kind in enumerate(self._spec.joint_types):
            if self._model.jnt_limited[i]:
                lo, hi = self._model.jnt_range[i]
                if not lo <= q[i] <= hi:
                    raise ValueError(f"q[{i}]: joint '{self._spec.joint_names[i]}' must be in "
                                     f"[{lo}, {hi}], got {q[i]}")
        keep = np.zeros(n)
        faults = []
        for f in self._faults:
            if f.active(self.time, self._tol):
                if f.kind == "stuck":
                    keep[f.joint] = self._applied[f.joint]
                # A fault that has struck stays struck when the clock is set back.
                f = dataclasses.replace(f, onset=min(f.onset, float(time)))
            faults.append(f)
        mujoco.mj_resetData(self._model, self._data)
        self._qpos[:] = q
        self._qvel[:] = qdot
        self._t0, self._k = float(time), 0
        self._data.time = self._t0
        self._command[:] = 0.0
        self._applied[:] = keep
        self._faults = faults
        mujoco.mj_forward(self._model, self._data)
        self._refresh()

    def set_command(self, effort) -> None:
        """Hold a new effort command from the current time on.

        Parameters
        ----------
        effort : array_like, shape (n,)
            N or N m per joint. Clipped to ``±effort_limit``; passive joints
            are forced to 0.

        Raises
        ------
        ValueError
            Naming ``effort`` if the shape is wrong or an entry is not finite
            (the held command is then unchanged).
        """
        effort = _vector("effort", effort, self._spec.n)
        # The passive joints' limit is 0, so the clip zeroes them too.
        np.clip(effort, -self._limit, self._limit, out=self._command)
        self._refresh()

    def brake(self, damping: float | None) -> None:
        """Engage (or with None release) the safe-state brake.

        While engaged, each actuated joint receives
        ``clip(-damping * qdot_i, ±limit_i)`` (evaluated every step) instead
        of the command. The discrete brake is stable and non-oscillating when
        ``damping * physics_dt`` is below the joint's effective inertia.

        Parameters
        ----------
        damping : float or None
            Gain in N s/m (slides) or N m s/rad (hinges), finite and >= 0.

        Raises
        ------
        ValueError
            Naming ``damping`` (nothing changes).
        """
        if damping is not None:
            if not _real(damping) or not math.isfinite(damping) or damping < 0.0:
                raise ValueError(f"damping: must be a finite number >= 0 or None, "
                                 f"got {damping!r}")
            damping = float(damping)
        self._brake = damping
        self._refresh()

    def inject_fault(self, joint_name: str, kind: str, fraction: float = 0.0,
                     at_time: float | None = None) -> ActuatorFault:
        """Make an actuator fail, now or at a simulation time.

        Parameters
        ----------
        joint_name : str
            An actuated joint without a fault yet.
        kind : str
            One of :data:`uam_sim.actuator_faults.FAULT_KINDS`.
        fraction : float
            For ``partial``, the share still applied, in [0, 1); must be in
            that range (and is ignored) for the other kinds.
        at_time : float or None
            Onset in s; None or a time not after ``time`` means now (the
            step starting at the current time is already affected).

        Returns
        -------
        ActuatorFault
            The recorded fault, its onset resolved to a number.

        Raises
        ------
        ValueError
            Naming ``joint_name`` (unknown, passive, already failed),
            ``kind``, ``fraction`` or ``at_time``; nothing changes then.
        """
        spec = self._spec
        if not isinstance(joint_name, str) or joint_name not in spec.joint_names:
            raise ValueError(f"joint_name: unknown joint {joint_name!r}; "
                             f"known: {list(spec.joint_names)}")
        j = spec.joint_names.index(joint_name)
        if not spec.actuated[j]:
            raise ValueError(f"joint_name: joint '{joint_name}' is passive; it has no "
                             f"actuator to fail")
        for f in self._faults:
            if f.joint == j:
                raise ValueError(f"joint_name: joint '{joint_name}' already has a "
                                 f"'{f.kind}' fault (onset {f.onset} s); call clear_faults()")
        if kind not in FAULT_KINDS:
            raise ValueError(f"kind: must be one of {list(FAULT_KINDS)}, got {kind!r}")
        if not _real(fraction) or not 0.0 <= fraction < 1.0:
            raise ValueError(f"fraction: must be a number in [0, 1), got {fraction!r}")
        if at_time is not None and (not _real(at_time) or not math.isfinite(at_time)):
            raise ValueError(f"at_time: must be a finite time in s or None, got {at_time!r}")
        now = self.time
        onset = now if at_time is None or at_time < now else float(at_time)
        fault = ActuatorFault(joint=j, kind=kind,
                              fraction=float(fraction) if kind == "partial" else 0.0,
                              onset=onset, joint_name=joint_name)
        self._faults.append(fault)
        self._refresh()
        return fault

    def clear_faults(self) -> None:
        """Repair every actuator (remove all faults, pending or active)."""
        self._faults.clear()
        self._refresh()

    # ------------------------------------------------------------------- time
    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps with the held command (and faults).

        Raises
        ------
        ValueError
            Naming ``n`` if it is not an integer >= 0.
        RuntimeError
            If the state became non-finite (the steps are kept).
        """
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 0:
            raise ValueError(f"n: must be an integer >= 0, got {n!r}")
        m, d = self._model, self._data
        t0, dt = self._t0, self._dt
        mj_step = mujoco.mj_step
        if not self._per_step:
            # Applied efforts are constant until something changes: let MuJoCo
            # run the steps in C, then fix the clock.
            mj_step(m, d, int(n))
            self._k += int(n)
            d.time = t0 + self._k * dt
        else:
            for _ in range(int(n)):
                mj_step(m, d)
                self._k += 1
                d.time = t0 + self._k * dt
                self._update_applied()
            self._per_step = self._brake is not None or pending(self._faults, d.time, self._tol)
        # One check per call (a sum is cheaper than isfinite().all()): with
        # auto-reset disabled a blown-up state shows up as inf/NaN here.
        if not math.isfinite(float(self._qpos.sum() + self._qvel.sum())):
            raise RuntimeError(f"simulation diverged (non-finite state) by t = {d.time:.6f} s")

    # -------------------------------------------------------------- internals
    def _update_applied(self) -> None:
        """Recompute the applied efforts at the current time and write ctrl."""
        source = self._scratch
        if self._brake is None:
            source[:] = self._command
        else:
            np.multiply(self._qvel, -self._brake, out=source)
            np.clip(source, -self._limit, self._limit, out=source)
        if self._faults:
            # stuck reads the previous applied vector, so write into the scratch
            # buffer and swap.
            apply_faults(self._faults, source, self._data.time, self._applied, out=source,
                         tol=self._tol)
        self._scratch, self._applied = self._applied, source
        if self._act_joint.size:
            np.take(self._applied, self._act_joint, out=self._ctrl)

    def _refresh(self) -> None:
        self._update_applied()
        self._per_step = self._brake is not None or pending(self._faults, self._data.time,
                                                            self._tol)
