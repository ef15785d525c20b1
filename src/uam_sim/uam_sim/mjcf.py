"""Generate the MuJoCo model (MJCF XML) of a planar robot from its parameters.

The XML is never hand-written: :func:`build_mjcf` turns a
:class:`~uam_common.robot_spec.RobotSpec` into a serial chain of bodies whose
dynamics are exactly the rigid-body model of the paper (eq. 1, no contacts), with the
robot file's gravity (zero for the paper's horizontal-plane robots) and viscous friction
``b_i qdot_i`` at every joint.

Conventions
-----------
* Joint ``i`` moves body ``i``; body ``i`` is the child of body ``i-1`` and
  its origin sits at ``link_length[i-1]`` along body ``i-1``'s x axis.
* ``slide_x`` / ``slide_y``: slide joint along the x / y axis of the parent
  body's frame (the world for the first joint; along or across the link after a
  hinge, since MuJoCo's joint axis is in the body frame); ``hinge``: rotation about
  z relative to the parent body, so a hinge angle is *relative* (an encoder
  reading), e.g. the paper's absolute angle of XYRR link 4 is ``q3 + q4``.
* MuJoCo's joint, qpos and dof order is the order of ``spec.joint_names``,
  and there is one actuator (``<joint>_motor``, gear 1) per actuated joint, in
  joint order. Units: SI (m, rad, kg, N, N m, s).

Modelling choices (the reasons are in the comments of :func:`build_mjcf`)
------------------------------------------------------------------------
* explicit ``<inertial>`` per body, ``inertiafromgeom="false"``: geoms are
  visual only and add no mass;
* RK4 integrator, gravity from ``spec.gravity`` (in the plane of the chain), contacts and
  auto-reset disabled;
* no armature, no friction loss; joint damping = viscous friction ``b_i``;
* slide joints limited to ``[position_min, position_max]``; hinges unlimited
  unless both their bounds are finite and below
  :data:`uam_common.robot_spec.UNLIMITED` in magnitude.
"""

from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

import numpy as np

from uam_common.robot_spec import UNLIMITED, RobotSpec

#: Rotational inertia (kg m^2) given to bodies that only translate, because
#: MuJoCo rejects moving bodies with an inertia component below mjMINVAL.
#: It provably has no effect: such a body's angular velocity is identically
#: zero (all its joints and all its ancestors' joints are slides), so its
#: rotational inertia is multiplied by zero in the kinetic energy, in the
#: joint-space inertia matrix (composite rigid body) and in the bias forces.
TRANSLATING_BODY_INERTIA = 1.0e-6

#: Smallest rotational inertia MuJoCo is given for a *rotating* body whose
#: ``link_inertia`` is 0 (a point mass on a massless rod). Unlike the value
#: above this one does enter the dynamics, with a relative error of about
#: ``POINT_MASS_INERTIA / (m d^2)``; none of the shipped robots uses it.
POINT_MASS_INERTIA = 1.0e-12

_AXES = {"slide_x": "1 0 0", "slide_y": "0 1 0", "hinge": "0 0 1"}


def _num(x: float) -> str:
    """A float as the shortest decimal that parses back to the same double."""
    return repr(float(x))


def _per_joint(field: str, values, default: np.ndarray, n: int) -> np.ndarray:
    """Validate an optional per-joint override: shape (n,), finite, >= 0."""
    if values is None:
        return np.asarray(default, dtype=float).copy()
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{field}: expected {n} numbers, got {values!r}") from None
    if arr.shape != (n,):
        raise ValueError(f"{field}: expected shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{field}: must be finite, got {arr.tolist()}")
    if np.any(arr < 0.0):
        raise ValueError(f"{field}: must be >= 0, got {arr.tolist()}")
    return arr.copy()


def resolve_overrides(spec: RobotSpec, friction=None, effort_limit=None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Effective per-joint viscous friction and effort limit.

    Parameters
    ----------
    spec : RobotSpec
        The robot.
    friction : array_like, shape (n,), optional
        Viscous friction b_i (N s/m or N m s/rad) replacing
        ``spec.viscous_friction``.
    effort_limit : array_like, shape (n,), optional
        Actuator bounds (N or N m) replacing ``spec.effort_limit``.

    Returns
    -------
    friction, effort_limit : ndarray, shape (n,)
        In joint order. Passive joints have limit 0.

    Raises
    ------
    ValueError
        Naming ``friction`` or ``effort_limit``: wrong shape, not finite,
        negative, a non-zero limit on a passive joint, or a zero limit on an
        actuated joint.
    """
    n = spec.n
    b = _per_joint("friction", friction, spec.viscous_friction, n)
    limit = _per_joint("effort_limit", effort_limit, spec.effort_limit, n)
    for i, name in enumerate(spec.joint_names):
        if spec.actuated[i] and not limit[i] > 0.0:
            raise ValueError(f"effort_limit: actuated joint '{name}' needs a limit > 0, "
                             f"got {limit[i]}")
        if not spec.actuated[i] and limit[i] != 0.0:
            raise ValueError(f"effort_limit: passive joint '{name}' must have limit 0, "
                             f"got {limit[i]}")
    return b, limit


def build_mjcf(spec: RobotSpec, friction: np.ndarray | None = None,
               effort_limit: np.ndarray | None = None, physics_dt: float = 1e-3) -> str:
    """Build the MJCF XML of ``spec``.

    Parameters
    ----------
    spec : RobotSpec
        The robot (joint order base to tip).
    friction : ndarray, shape (n,), optional
        Viscous friction b_i per joint (N s/m or N m s/rad), default
        ``spec.viscous_friction``; becomes the joint ``damping``.
    effort_limit : ndarray, shape (n,), optional
        Actuator bound per joint (N or N m), default ``spec.effort_limit``;
        becomes the motor's ``ctrlrange = [-limit, limit]``.
    physics_dt : float
        Integration step in s (``<option timestep>``), > 0.

    Returns
    -------
    str
        The MJCF document; ``mujoco.MjModel.from_xml_string`` accepts it.

    Raises
    ------
    ValueError
        Naming the argument: bad ``physics_dt``, bad override (see
        :func:`resolve_overrides`).
    """
    if isinstance(physics_dt, bool) or not isinstance(physics_dt, (int, float, np.floating)) \
            or not math.isfinite(physics_dt) or physics_dt <= 0.0:
        raise ValueError(f"physics_dt: must be a finite number > 0 s, got {physics_dt!r}")
    b, limit = resolve_overrides(spec, friction, effort_limit)
    n = spec.n
    gx, gy = (float(v) for v in spec.gravity)

    lines = [f'<mujoco model={quoteattr(spec.name)}>',
             # inertiafromgeom="false": masses come from <inertial> only; the
             # capsules below are for the viewer and must not add mass.
             '  <compiler angle="radian" inertiafromgeom="false" autolimits="false"/>',
             # RK4: 4th order, so 1 ms steps reproduce the continuous model to
             # ~1e-12 per step and conserve energy to ~1e-9 over minutes; the
             # default semi-implicit Euler is 1st order (errors ~1e-3 over 10 s)
             # and integrates damping implicitly, which changes the friction
             # model. Under RK4 damping is the explicit force -b qdot, exactly
             # the paper's viscous friction, and ctrl is held over the step
             # (zero-order hold, as a digital controller applies it).
             f'  <option timestep="{_num(physics_dt)}" gravity="{_num(gx)} {_num(gy)} 0" '
             'integrator="RK4">',
             # No contacts (nothing collides anyway), and no silent auto-reset
             # to qpos0 on a bad state: the engine reports divergence instead.
             '    <flag contact="disable" autoreset="disable"/>',
             '  </option>',
             '  <default>',
             '    <geom contype="0" conaffinity="0" group="1"/>',
             '  </default>',
             '  <worldbody>',
             '    <light pos="0 0 5" dir="0 0 -1" directional="true"/>',
             '    <geom name="floor" type="plane" size="25 25 0.01" pos="0 0 -0.05"'
             ' rgba="0.85 0.85 0.85 1" group="0"/>']
    indent = "    "
    rotates = False  # whether this body or an ancestor has a hinge
    for i in range(n):
        name, kind = spec.joint_names[i], spec.joint_types[i]
        rotates = rotates or kind == "hinge"
        pos = 0.0 if i == 0 else float(spec.link_length[i - 1])
        lines.append(f'{indent}<body name={quoteattr("link_" + name)} pos="{_num(pos)} 0 0">')
        indent += "  "
        if kind == "hinge" and abs(spec.position_min[i]) < UNLIMITED \
                and abs(spec.position_max[i]) < UNLIMITED:
            limits = f'limited="true" range="{_num(spec.position_min[i])} ' \
                     f'{_num(spec.position_max[i])}"'
        elif kind == "hinge":
            limits = 'limited="false"'
        else:
            limits = f'limited="true" range="{_num(spec.position_min[i])} ' \
                     f'{_num(spec.position_max[i])}"'
        lines.append(f'{indent}<joint name={quoteattr(name)} type="{"hinge" if kind == "hinge" else "slide"}"'
                     f' axis="{_AXES[kind]}" pos="0 0 0" {limits} damping="{_num(b[i])}"'
                     ' armature="0" frictionloss="0" stiffness="0"/>')
        izz = float(spec.link_inertia[i])
        if izz <= 0.0:
            # Translating body: any value works (multiplied by zero angular
            # velocity); rotating point mass: the smallest MuJoCo accepts.
            izz = POINT_MASS_INERTIA if rotates else TRANSLATING_BODY_INERTIA
        # The body never tilts (all hinges are about z), so its angular
        # velocity is along z, a principal axis: the kinetic energy is
        # izz w^2 / 2 and the gyroscopic term w x (I w) is zero. ixx = iyy
        # are therefore irrelevant; they are chosen >= izz so that MuJoCo's
        # triangle inequality (ixx + iyy >= izz, ...) holds.
        ixy = max(izz, TRANSLATING_BODY_INERTIA)
        lines.append(f'{indent}<inertial pos="{_num(spec.link_com[i])} 0 0" '
                     f'mass="{_num(spec.link_mass[i])}" '
                     f'diaginertia="{_num(ixy)} {_num(ixy)} {_num(izz)}"/>')
        length = float(spec.link_length[i])
        if kind == "hinge":
            lines.append(f'{indent}<geom name={quoteattr("geom_" + name)} type="capsule" '
                         f'fromto="0 0 0 {_num(max(length, 1e-3))} 0 0" size="0.03" '
                         'rgba="0.2 0.4 0.8 1"/>')
            lines.append(f'{indent}<site name={quoteattr("com_" + name)} '
                         f'pos="{_num(spec.link_com[i])} 0 0" size="0.04" rgba="1 0.5 0 1"/>')
        else:
            lines.append(f'{indent}<geom name={quoteattr("geom_" + name)} type="box" '
                         'size="0.12 0.08 0.03" rgba="0.5 0.5 0.5 1"/>')
    for i in reversed(range(n)):
        indent = indent[:-2]
        lines.append(f"{indent}</body>")
    lines.append('  </worldbody>')
    actuators = [i for i in range(n) if spec.actuated[i]]
    if actuators:
        lines.append('  <actuator>')
        for i in actuators:
            name = spec.joint_names[i]
            lines.append(f'    <motor name={quoteattr(name + "_motor")} joint={quoteattr(name)} '
                         f'gear="1" ctrllimited="true" '
                         f'ctrlrange="{_num(-limit[i])} {_num(limit[i])}"/>')
        lines.append('  </actuator>')
    lines.append('</mujoco>')
    return "\n".join(lines) + "\n"
