"""The structural control properties of Sect. IV of the paper for any planar chain (no rclpy).

:func:`analyze` computes with the closed-form model of :mod:`uam_control.models.planar_chain`
(``M q'' + C q' + G + B q' = S^T u``) the columns of Table I: the equilibria (``g_u(q) =
0``, the actuated joints held by ``u = g_a(q)``), the Kalman rank of the linearization at
each (Sect. IV-B), the integrability of the passive joints' constraint (eq. 3; Oriolo and
Nakamura, CDC 1991: partly iff ``g_u`` is constant and ``q_u`` does not appear in ``M``;
completely iff moreover ``g_u = 0`` and the 1-forms ``M_uu^-1 M_ua dq_a`` are exact), the
CP-hinged chains of Sect. VI whose flat output is known, and the laws designed for the
robot as it is (:data:`~uam_control.analysis.designed_laws.LAW_RULES`). Every check is
numerical (finite differences at random
configurations of a fixed seed) and reports its residual, to compare with Table I.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np
from scipy import optimize

from uam_common.angles import wrap_angles
from uam_common.robot_spec import CP_TOLERANCE, UNLIMITED, RobotSpec
from uam_control.analysis.designed_laws import designed_laws
from uam_control.models.planar_chain import PlanarChainModel

__all__ = ["Equilibrium", "Integrability", "FlatOutput", "StructuralProperties",
           "TABLE_ONE", "COLUMNS", "analyze", "quick_analysis", "table_one_label"]

#: A singular value of the (time-scaled) Kalman matrix counts above this fraction of the
#: largest: A is accurate to ~1e-12 (five-point dG/dq), and the 10-state Kalman matrix of
#: the CP-hinged (XY)_a (RRR)_u chain under gravity has genuine singular values near 4e-10.
RANK_TOLERANCE = 1e-12
#: PBH margin below which a mode is uncontrollable (the report warns on a disagreement).
PBH_TOLERANCE = 1e-8
#: ``max |dM/dq_u| / max |M|`` (per m or rad) below which ``q_u`` is cyclic, and the
#: relative curl of ``M_uu^-1 M_ua dq_a`` below which the 1-forms are exact.
CYCLIC_TOLERANCE = CURL_TOLERANCE = 1e-7
#: ``|g_u|`` below this fraction of ``m_total |g| (1 m + lengths + com offsets)`` is zero.
GRAVITY_TOLERANCE = 1e-9
STEP = 1e-5  #: central-difference step, m or rad
SAMPLES, SEED = 24, 2002  #: random configurations of the checks, and their seed

#: The columns of Table I.
COLUMNS = ("controllability", "trajectory planning/tracking", "set-point regulation")

#: Table I as printed: row -> the three :data:`COLUMNS` (keys as :func:`table_one_label`).
TABLE_ONE = {
    "R_u R_a": ("integrable [41]", "-", "-"),
    "R_a R_u": ("not STLC or STLCC [8]", "open",
                "periodic/Poincare [39], iterative steering [19]"),
    "R_u R_a + gravity (Acrobot)": ("linearly controllable, not STLC or STLCC [8]",
                                    "output tracking [4]",
                                    "energetic [48], iterative steering [20]"),
    "R_a R_u + gravity (Pendubot)": ("linearly controllable, not STLC or STLCC [8]",
                                     "output tracking [42]",
                                     "energetic [50], passivity based [26], [44]"),
    "P_u R_a": ("integrable [15]", "-", "-"),
    "P_a R_u": ("not STLC or STLCC [8]", "open", "iterative steering [15]"),
    "R_u P_a": ("integrable [29]", "-", "-"),
    "R_a P_u": ("not STLC or STLCC [8]", "open", "iterative steering [29]"),
    "R_u (RR)_a": ("KC, STLCC [9]", "decoupling vectors [9]", "open"),
    "R_a R_u R_a": ("STLC [13], KC, STLCC [9]", "decoupling vectors [9]", "open"),
    "(XY)_a R_u": ("STLC [3], KC [9], STLCC [34]",
                   "elementary maneuvers [3], DFL [21], decoupling vectors [9]",
                   "vanishing trajectory [55], variable deadbeat [36]"),
    "(XY)_a R_u + gravity": ("linearly controllable, STLC [13], STLCC", "DFL [22]", "open"),
    "[(n-1)X]_a R_u": ("KC, STLC, STLCC", "DFL [23]", "open"),
    "[(n-1)X]_a R_u + gravity": ("linearly controllable, STLC, STLCC", "DFL [23]", "open"),
    "(XY)_a (nR)_u (CP_i hinged)": ("open", "DFL [30], elementary maneuvers [45]", "open"),
    "(XY)_a (nR)_u + gravity (CP_i hinged)": ("linearly controllable", "DFL [30]", "open"),
}


@dataclass(frozen=True)
class Equilibrium:
    """One equilibrium and the linearization ``x' = A x + B u`` there.

    Attributes
    ----------
    q, label, effort, passive_gravity : tuple, str, tuple, float
        Configuration at rest (m or rad); e.g. ``"q1 hanging, q2 inverted"``; the
        actuated efforts holding it, ``u = g_a(q)``; ``max |g_u(q)|`` (N or N m).
    kalman_rank, state_dim, singular_values, alpha, beta : int, int, tuple, float, float
        Rank of ``[B, AB, ..., A^(2n-1) B]``, ``2n``, and the singular values (largest first)
        of that of ``(A / alpha, B / beta)``, ``alpha = ||A||_2``, ``beta = ||B||_2`` (or 1).
    pbh_margin, gravity_gradient_rank : float, int
        ``min over the eigenvalues l of A of sigma_min[A - l I, B] / sigma_max[A, B]``
        (scaled; 0: an uncontrollable mode) and the rank of ``d g_u / dq``.
    """

    q: tuple
    label: str
    effort: tuple
    passive_gravity: float
    kalman_rank: int
    state_dim: int
    singular_values: tuple
    alpha: float
    beta: float
    pbh_margin: float
    gravity_gradient_rank: int

    @property
    def linearly_controllable(self) -> bool:
        return self.kalman_rank == self.state_dim


@dataclass(frozen=True)
class Integrability:
    """The Oriolo-Nakamura conditions on the passive joints' constraint (eq. 3).

    Attributes
    ----------
    partly, completely : bool
        A first integral exists (``p_u + B_uu q_u + g_u t``); with ``p_u = 0`` the passive
        coordinates are functions of the actuated ones (holonomic).
    passive_gravity_variation, passive_gravity_max, passive_in_inertia : float
        ``max |g_u(q) - g_u(q')|``, ``max |g_u(q)|`` (N or N m) and ``max |dM/dq_u| /
        max |M|`` (1/m or 1/rad; 0: ``q_u`` cyclic) over the samples.
    curl : float or None
        ``max |dw_rj/dq_ak - dw_rk/dq_aj| / max |dw/dq_a|``, ``w = M_uu^-1 M_ua`` (0 for
        one actuated coordinate; None when not partly integrable: ``w`` depends on ``q_u``).
    passive_friction, summary : float, str
        ``max b_u`` (keeps the first integral, prevents complete integrability); the
        verdict: the first integral, or the conditions that fail and by how much.
    """

    partly: bool
    completely: bool
    passive_gravity_variation: float
    passive_gravity_max: float
    passive_in_inertia: float
    curl: float | None
    passive_friction: float
    summary: str


@dataclass(frozen=True)
class FlatOutput:
    """The CP-hinged chain check (Sect. VI).

    Attributes
    ----------
    cp_hinged : bool
        Two actuated joints moving the base of ``n >= 1`` passive hinges in the plane,
        each hinge after the first at the previous link's centre of percussion
        ((XY)_a (nR)_u), or one passive hinge after ``>= 2`` actuated joints.
    n, k : int, tuple of float
        Passive hinges (0 when not such a chain); each passive link's CP, m.
    description : str
        The flat output, or why none is known.
    """

    cp_hinged: bool
    n: int
    k: tuple
    description: str


@dataclass(frozen=True)
class StructuralProperties:
    """Everything :func:`analyze` finds for one robot.

    Attributes
    ----------
    robot, structure, joint_names, joint_types, actuated, gravity, table_one_row
        From the robot file (``gravity`` in m/s^2); the Table I label.
    gravity_on_passive, passive_gravity_max : bool, float
        ``max |g_u|`` over the random configurations (N or N m) above its tolerance.
    equilibria, integrability, flat_output
        :class:`Equilibrium` s (lowest energy first), :class:`Integrability`, :class:`FlatOutput`.
    designed_laws, reason : dict, str
        Goal kind -> law (:data:`~uam_control.analysis.designed_laws.LAW_RULES`); why
        there is none ("" when there is one).
    tolerances : dict
        The tolerances used, by name.
    """

    robot: str
    structure: str
    joint_names: tuple
    joint_types: tuple
    actuated: tuple
    gravity: tuple
    table_one_row: str
    gravity_on_passive: bool
    passive_gravity_max: float
    equilibria: tuple
    integrability: Integrability
    flat_output: FlatOutput
    designed_laws: Mapping[str, str] = field(default_factory=dict)
    reason: str = ""
    tolerances: Mapping[str, float] = field(default_factory=dict)

    @property
    def n_passive(self) -> int:
        return self.actuated.count(False)

    @property
    def has_gravity(self) -> bool:
        return any(g != 0.0 for g in self.gravity)

    @property
    def linearly_controllable(self) -> bool:
        """At every equilibrium analyzed (False when there is none)."""
        return bool(self.equilibria) and all(e.linearly_controllable for e in self.equilibria)

    def table_one(self) -> tuple | None:
        """The printed Table I entry of this robot's row (see :data:`COLUMNS`), or None."""
        key, gravity = self.table_one_row, " + gravity" if self.has_gravity else ""
        if self.flat_output.cp_hinged and self.flat_output.n >= 2:
            key = f"(XY)_a (nR)_u{gravity} (CP_i hinged)"
        elif self.flat_output.cp_hinged and self.actuated.index(False) >= 3:
            key = f"[(n-1)X]_a R_u{gravity}"
        return TABLE_ONE.get(key)

    def report(self) -> str:
        """The multi-line text ``analyze_robot`` prints."""
        joints = ", ".join(f"{n} ({t}, {'actuated' if a else 'passive'})" for n, t, a in
                           zip(self.joint_names, self.joint_types, self.actuated))
        lines = [f"{self.robot}: {self.table_one_row}; {joints}; g = {_fmt(self.gravity)} m/s^2",
                 f"  gravity on the passive joints: {'yes' if self.gravity_on_passive else 'no'}"
                 f" (max |g_u| = {self.passive_gravity_max:.4g} over {SAMPLES} random "
                 f"configurations)"]
        for e in self.equilibria:
            lines += [f"  equilibrium q = {_fmt(e.q)}: {e.label}; u = {_fmt(e.effort)}, "
                      f"|g_u| = {e.passive_gravity:.2g}",
                      f"    Kalman rank {e.kalman_rank} of {e.state_dim} (relative tolerance "
                      f"{RANK_TOLERANCE:g}; A/{e.alpha:.4g}, B/{e.beta:.4g}), singular values "
                      f"{_fmt(e.singular_values, '.3g')}; PBH margin {e.pbh_margin:.3g}; "
                      f"rank d g_u/dq = {e.gravity_gradient_rank}"]
            if e.linearly_controllable != (e.pbh_margin > PBH_TOLERANCE):
                lines.append(f"    WARNING: the PBH test (margin {e.pbh_margin:.3g}, tolerance "
                             f"{PBH_TOLERANCE:g}) disagrees with the Kalman rank")
        i, f = self.integrability, self.flat_output
        lines += [f"  integrability: max |dM/dq_u|/max|M| = {i.passive_in_inertia:.3g}, "
                  f"g_u variation = {i.passive_gravity_variation:.3g}, max |g_u| = "
                  f"{i.passive_gravity_max:.3g}, curl = "
                  f"{'not checked' if i.curl is None else format(i.curl, '.3g')}, max b_u = "
                  f"{i.passive_friction:.3g}: {i.summary}",
                  f"  flat output: {f.description}"
                  + (f" (n = {f.n}, k = {_fmt(f.k)} m)" if f.cp_hinged else "")]
        for column, ours, theirs in zip(COLUMNS, self._columns(),
                                        self.table_one() or (None,) * 3):
            lines.append(f"  {column}: {ours}" + (f"   [Table I: {theirs}]" if theirs else ""))
        return "\n".join(lines + ([f"  no law: {self.reason}"] if self.reason else []))

    def _columns(self) -> tuple:
        count, ok = len(self.equilibria), sum(e.linearly_controllable for e in self.equilibria)
        ranks = "/".join(str(r) for r in sorted({e.kalman_rank for e in self.equilibria}))
        where = ("the equilibrium" if count == 1 else f"all {count} equilibria" if ok == count
                 else f"any of the {count} equilibria" if not ok else f"{ok} of {count} equilibria")
        control = (f"{'' if ok else 'not '}linearly controllable at {where} (Kalman rank "
                   f"{ranks} of {2 * len(self.actuated)})" if count else
                   "no equilibrium: the gravity torque on the passive joints does not vanish")
        if self.n_passive:
            i, n_a = self.integrability, len(self.actuated) - self.n_passive
            control += "; " + ("integrable (completely)" if i.completely else
                               "integrable (partly)" if i.partly else "not integrable")
            if ok and n_a < self.n_passive:
                control += (f" (although m = {n_a} < n - m = {self.n_passive}: Sect. IV-B's "
                            f"necessary condition 1 fails)")
        laws = self.designed_laws
        return control, laws.get("track", "none designed"), laws.get("regulate", "none designed")


# -- analysis ------------------------------------------------------------------------------
def analyze(spec: RobotSpec, q_equilibrium=None, linearize: bool = True
            ) -> StructuralProperties:
    """The structural control properties of ``spec`` as it is.

    Parameters
    ----------
    spec : RobotSpec
        Any chain, e.g. after a fault (``spec.with_passive([...])``).
    q_equilibrium : array_like, shape (n,), optional
        Where to analyze (m or rad): the equilibrium without gravity on the passive joints;
        otherwise its actuated coordinates are held and its passive ones start the search
        of ``g_u = 0``. Default: the middle of each finite joint range, else 0.
    linearize : bool
        False: no equilibria and no Kalman ranks (``equilibria`` empty), the part the law
        choice needs (integrability, gravity, flat output), a few ms.

    Returns
    -------
    StructuralProperties
    """
    model = PlanarChainModel.from_spec(spec)
    actuated = np.asarray(spec.actuated, dtype=bool)
    passive = np.flatnonzero(~actuated)
    rng = np.random.default_rng(SEED)
    samples = [_random_configuration(spec, rng) for _ in range(SAMPLES)]
    scale = float(np.sum(spec.link_mass) * np.linalg.norm(spec.gravity)
                  * (1.0 + np.sum(np.abs(spec.link_length)) + np.sum(np.abs(spec.link_com))))
    g_tol = GRAVITY_TOLERANCE * max(scale, 1.0)
    g_u = np.array([model.gravity_torque(q)[passive] for q in samples]).reshape(SAMPLES, -1)
    g_max = float(np.max(np.abs(g_u), initial=0.0))
    q0 = _reference_configuration(spec, q_equilibrium)
    found = _equilibria(spec, model, q0, passive, g_max > g_tol, g_tol) if linearize else []
    flat = _flat_output(spec, model, samples[0])
    props = StructuralProperties(
        robot=spec.name, structure=spec.structure, joint_names=tuple(spec.joint_names),
        joint_types=tuple(spec.joint_types), actuated=tuple(bool(a) for a in actuated),
        gravity=_floats(spec.gravity), table_one_row=table_one_label(spec, flat),
        gravity_on_passive=g_max > g_tol, passive_gravity_max=g_max,
        equilibria=tuple(_linearization(model, q, label, actuated) for q, label in found),
        integrability=_integrability(spec, model, samples, g_u, g_tol), flat_output=flat,
        tolerances={"rank (relative singular value)": RANK_TOLERANCE,
                    "pbh (relative)": PBH_TOLERANCE, "gravity (N or N m)": g_tol,
                    "cyclic (relative)": CYCLIC_TOLERANCE, "curl (relative)": CURL_TOLERANCE,
                    "cp (relative)": CP_TOLERANCE, "finite-difference step (m or rad)": STEP})
    laws, reason = designed_laws(props)
    return dataclasses.replace(props, designed_laws=laws, reason=reason)


_QUICK: dict = {}


def quick_analysis(spec: RobotSpec) -> StructuralProperties:
    """``analyze(spec, linearize=False)``, cached by the robot's numbers and actuation (the
    law choice reads it in the supervisor's and the controller's loops)."""
    key = (spec.name, tuple(spec.joint_names), tuple(spec.joint_types),
           tuple(bool(a) for a in spec.actuated),
           *(tuple(float(v) for v in getattr(spec, f)) for f in
             ("gravity", "link_mass", "link_com", "link_inertia", "link_length",
              "viscous_friction", "position_min", "position_max")))
    if key not in _QUICK:
        _QUICK[key] = analyze(spec, linearize=False)
    return _QUICK[key]


def table_one_label(spec: RobotSpec, flat: FlatOutput | None = None) -> str:
    """The robot's Table I name, e.g. ``"P_a R_u"``, ``"R_u R_a + gravity (Acrobot)"``,
    ``"(XY)_a (3R)_u (CP_i hinged)"``: slides are P, hinges R, a/u actuated/unactuated,
    two leading actuated slides (XY)_a, a run of k >= 2 equal joints (RR) or (kR)."""
    types, act = tuple(spec.joint_types), tuple(bool(a) for a in spec.actuated)
    parts, start = [], 0
    if len(types) >= 2 and act[0] and act[1] and "hinge" not in types[:2] \
            and types[0] != types[1]:
        parts, start = ["(XY)_a"], 2
    tokens = [("R" if t == "hinge" else "P", "a" if a else "u")
              for t, a in zip(types[start:], act[start:])]
    for (letter, sub), run in itertools.groupby(tokens):
        k = len(list(run))
        parts.append(f"{letter}_{sub}" if k == 1 else
                     f"({letter * 2 if k == 2 else f'{k}{letter}'})_{sub}")
    label = " ".join(parts)
    if np.any(np.asarray(spec.gravity) != 0.0):
        label += " + gravity"
        if types == ("hinge", "hinge") and act.count(True) == 1:
            label += " (Pendubot)" if act[0] else " (Acrobot)"
    if flat is not None and flat.cp_hinged and flat.n >= 2:
        label += " (CP_i hinged)"
    return label


def _random_configuration(spec: RobotSpec, rng) -> np.ndarray:
    """Hinges uniform in (-pi, pi); slides within 1 m of their middle, inside the range."""
    mid = _reference_configuration(spec, None)
    half = np.minimum(1.0, 0.5 * (spec.position_max - spec.position_min))
    hinge = np.array([t == "hinge" for t in spec.joint_types])
    return np.where(hinge, rng.uniform(-math.pi, math.pi, spec.n),
                    mid + rng.uniform(-1.0, 1.0, spec.n) * half)


def _reference_configuration(spec: RobotSpec, q) -> np.ndarray:
    if q is not None:
        q = np.array(q, dtype=float)
        if q.shape != (spec.n,):
            raise ValueError(f"q_equilibrium: expected {spec.n} values, got shape {q.shape}")
        return q
    lo, hi = np.asarray(spec.position_min), np.asarray(spec.position_max)
    finite = (np.abs(lo) < UNLIMITED) & (np.abs(hi) < UNLIMITED)
    return np.where(finite, 0.5 * (lo + hi), 0.0)


def _equilibria(spec, model, q0, passive, gravity_on_passive, g_tol) -> list:
    """``[(q, label)]``: the distinct solutions of ``g_u(q) = 0``, lowest energy first."""
    if passive.size == 0 or not gravity_on_passive:
        return [(q0, "any configuration at rest (no gravity torque on the passive joints)")]
    hinge = np.array([spec.joint_types[i] == "hinge" for i in passive])

    def g_u(x):
        q = q0.copy()
        q[passive] = x
        return model.gravity_torque(q)[passive]

    def jac(x):
        return np.column_stack([(g_u(x + STEP * e) - g_u(x - STEP * e)) / (2 * STEP)
                                for e in np.eye(x.size)])

    rng = np.random.default_rng(SEED)
    spread = [g_u(q0[passive] + rng.uniform(-math.pi, math.pi, passive.size)) for _ in range(8)]
    if max(np.max(np.abs(spread)), np.max(np.abs(g_u(q0[passive])))) <= g_tol:
        return [(q0, "any passive configuration at rest (no gravity torque on the passive "
                     "joints with the actuated ones there)")]
    offsets = [(0.0, 0.5 * math.pi, math.pi, -0.5 * math.pi) if h else (0.0, 0.5, -0.5)
               for h in hinge]
    points = []
    for offset in itertools.product(*offsets):
        x = optimize.root(g_u, q0[passive] + np.array(offset), jac=jac, tol=1e-15).x
        x = np.where(hinge, wrap_angles(x), x)
        quarter = np.round(x / (0.5 * math.pi)) * 0.5 * math.pi   # (tidy 1e-15 to 0)
        x = np.where(hinge & (np.abs(x - quarter) < 1e-10), np.where(
            quarter == -math.pi, math.pi, quarter), x)
        if np.max(np.abs(g_u(x))) <= g_tol and all(np.max(np.abs(np.where(
                hinge, wrap_angles(x - r[passive]), x - r[passive]))) > 1e-6 for r in points):
            points.append(q0.copy())
            points[-1][passive] = x
    if not points:   # no root with these actuated coordinates: let them move too
        sol = optimize.least_squares(lambda q: model.gravity_torque(q)[passive], q0,
                                     method="trf", xtol=1e-15, ftol=1e-15, gtol=1e-15)
        if np.max(np.abs(model.gravity_torque(sol.x)[passive])) <= g_tol:
            points = [sol.x]
    points.sort(key=model.potential_energy)
    return [(q, _equilibrium_label(spec, model, q, passive)) for q in points]


def _equilibrium_label(spec, model, q, passive) -> str:
    """Each hinge link hanging / inverted / at an angle, and each passive slide's value."""
    kin, words = model.kinematics(q), []
    down = np.asarray(spec.gravity) / np.linalg.norm(spec.gravity)
    for i, (name, kind) in enumerate(zip(spec.joint_names, spec.joint_types)):
        c = float(np.dot([math.cos(kin.angles[i]), math.sin(kin.angles[i])], down))
        if kind != "hinge":
            words += [f"{name} = {q[i]:.4g} m"] if i in passive else []
        elif c > 1 - 1e-9 or c < -1 + 1e-9:
            words.append(f"{name} {'hanging' if c > 0 else 'inverted'}")
        else:
            words.append(f"{name} {math.degrees(math.acos(c)):.1f} deg from hanging")
    return ", ".join(words)


def _linearization(model, q, label, actuated) -> Equilibrium:
    """``x' = A x + B u`` at ``(q, 0, g_a(q))`` (the derivative of ``M^-1`` multiplies
    ``u - G = 0`` there), its Kalman rank and PBH margin."""
    n = model.n
    m_inv = np.linalg.inv(model.inertia(q))
    dg = _gravity_gradient(model, q)
    a = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-m_inv @ dg, -m_inv @ np.diag(model.friction)]])
    b = np.vstack([np.zeros((n, int(actuated.sum()))), m_inv @ np.eye(n)[:, actuated]])
    alpha = float(np.linalg.norm(a, 2)) or 1.0
    beta = (float(np.linalg.norm(b, 2)) if b.size else 0.0) or 1.0
    blocks = [b / beta]
    for _ in range(2 * n - 1):
        blocks.append((a / alpha) @ blocks[-1])
    s = np.linalg.svd(np.hstack(blocks), compute_uv=False) if b.size else np.zeros(1)
    rank = int(np.sum(s > RANK_TOLERANCE * s[0])) if s[0] > 0 else 0
    ab = np.hstack([a / alpha, b / beta])
    shift = np.hstack([np.eye(2 * n), np.zeros_like(b)])
    pbh = min(np.linalg.svd(ab - lam * shift, compute_uv=False)[-1]
              for lam in np.linalg.eigvals(a / alpha)) / np.linalg.norm(ab, 2)
    g, grad_tol = model.gravity_torque(q), 1e-7 * max(np.max(np.abs(dg)), 1e-300)
    return Equilibrium(
        q=_floats(q), label=label, effort=_floats(g[actuated]),
        passive_gravity=float(np.max(np.abs(g[~actuated]), initial=0.0)), kalman_rank=rank,
        state_dim=2 * n, singular_values=_floats(s), alpha=alpha, beta=beta,
        pbh_margin=float(pbh), gravity_gradient_rank=int(np.linalg.matrix_rank(
            dg[~actuated], tol=grad_tol)) if (~actuated).any() else 0)


def _gravity_gradient(model, q) -> np.ndarray:
    """``dG/dq`` by the five-point stencil (error ~1e-12 of ``|G|``), shape (n, n)."""
    h, g = 2e-3, model.gravity_torque
    return np.column_stack([(8 * (g(q + h * e) - g(q - h * e)) - g(q + 2 * h * e)
                             + g(q - 2 * h * e)) / (12 * h) for e in np.eye(model.n)])


def _integrability(spec, model, samples, g_u, g_tol) -> Integrability:
    actuated = np.asarray(spec.actuated, dtype=bool)
    passive, active = np.flatnonzero(~actuated), np.flatnonzero(actuated)
    if passive.size == 0:
        return Integrability(False, False, 0.0, 0.0, 0.0, None, 0.0,
                             "no passive joints: no constraint")
    names = [spec.joint_names[i] for i in passive]
    variation, g_max = float(np.max(np.abs(g_u - g_u[0]))), float(np.max(np.abs(g_u)))
    in_inertia, worst = 0.0, names[0]
    for q in samples[:8]:
        m_max = np.max(np.abs(model.inertia(q)))
        for i, name in zip(passive, names):
            e = np.eye(spec.n)[i] * STEP
            dm = np.max(np.abs(model.inertia(q + e) - model.inertia(q - e))) / (2 * STEP)
            if dm / m_max > in_inertia:
                in_inertia, worst = dm / m_max, name
    friction = float(np.max(spec.viscous_friction[passive]))
    cyclic, constant = bool(in_inertia <= CYCLIC_TOLERANCE), bool(variation <= g_tol)
    failing = []
    if not constant:
        failing.append(f"the gravity torque on the passive joints varies by {variation:.3g}")
    if not cyclic:
        failing.append(f"{worst} appears in M (max |dM/d{worst}|/max|M| = {in_inertia:.3g})")
    partly, curl = cyclic and constant, None
    if partly:
        curl = _curl(spec, model, samples[:6], passive, active)
        if g_max > g_tol:
            failing.append(f"g_u = {g_max:.3g} is constant but not zero")
        if friction > 0.0:
            failing.append(f"passive friction b_u = {friction:.3g}")
        if curl > CURL_TOLERANCE:
            failing.append(f"the 1-forms M_uu^-1 M_ua dq_a are not exact (relative curl "
                           f"{curl:.3g})")
    completely = partly and not failing
    p_u = f"p_u = M[{','.join(names)}, :](q_a) q'"
    if completely:
        summary = (f"completely integrable ({p_u} is conserved; from rest q_u = q_u(0) - "
                   f"integral of M_uu^-1 M_ua dq_a, "
                   f"{'one actuated coordinate' if active.size == 1 else 'exact'})")
    elif partly:
        summary = (f"partly integrable ({p_u} + B_uu q_u + g_u t is conserved), not "
                   f"completely: " + "; ".join(failing))
    else:
        summary = "not integrable: " + "; ".join(failing)
    return Integrability(partly, completely, variation, g_max, float(in_inertia), curl,
                         friction, summary)


def _curl(spec, model, samples, passive, active) -> float:
    """Relative curl of the rows of ``w(q_a) = M_uu^-1 M_ua`` (0 for one actuated joint)."""
    def w(q):
        m = model.inertia(q)
        return np.linalg.solve(m[np.ix_(passive, passive)], m[np.ix_(passive, active)])

    curl = size = 0.0
    for q in samples:   # dw[k][r, j] = d w_rj / d q_ak
        dw = [(w(q + e) - w(q - e)) / (2 * STEP) for e in STEP * np.eye(spec.n)[active]]
        size = max([size] + [np.max(np.abs(d)) for d in dw])
        curl = max([curl] + [np.max(np.abs(dw[k][:, j] - dw[j][:, k]))
                             for j, k in itertools.combinations(range(active.size), 2)])
    return float(curl / size) if size > 0.0 else 0.0


def _flat_output(spec: RobotSpec, model, q) -> FlatOutput:
    """Is ``spec`` a CP-hinged (XY)_a (nR)_u or ((n-1)X)_a R_u chain (at a generic ``q``)?"""
    act, types, names = list(map(bool, spec.actuated)), spec.joint_types, spec.joint_names

    def no(why):
        return FlatOutput(False, 0, (), f"not a CP-hinged chain: {why}: no flat output known")

    if all(act):
        return FlatOutput(False, 0, (), "fully actuated: every output is flat")
    first = act.index(False)
    if any(act[first:]):
        return no(f"actuated {names[first + act[first:].index(True)]} follows passive "
                  f"{names[first]}")
    slides = [names[i] for i in range(first, spec.n) if types[i] != "hinge"]
    if slides:
        return no(f"passive {slides[0]} is a slide")
    rubbing = [names[i] for i in range(first, spec.n) if spec.viscous_friction[i] > 0.0]
    if rubbing:
        return no(f"passive {rubbing[0]} has viscous friction (the CP lemma needs "
                  f"frictionless hinges)")
    if first < 2:
        return no(f"{first} actuated joint before the passive hinges, (XY)_a needs two")
    if first > 2 and spec.n - first > 1:
        return no(f"{first} actuated joints and {spec.n - first} passive hinges")
    base = np.column_stack([(model.kinematics(q + STEP * e).origins[first]
                             - model.kinematics(q - STEP * e).origins[first]) / (2 * STEP)
                            for e in np.eye(spec.n)[:first]])
    if np.linalg.matrix_rank(base, tol=1e-6) < 2:
        return no(f"the actuated joints move {names[first]} along one direction only")
    for i in range(first + 1, spec.n):
        k = spec.centre_of_percussion(i - 1)
        if abs(spec.link_length[i - 1] - k) > CP_TOLERANCE * k:
            return no(f"{names[i]} sits {spec.link_length[i - 1]:.6g} m along link "
                      f"{names[i - 1]}, whose centre of percussion is at k = {k:.6g} m")
    k = tuple(spec.centre_of_percussion(i) for i in range(first, spec.n))
    return FlatOutput(True, len(k), k, f"the centre of percussion of link {names[-1]}, "
                                        f"{k[-1]:.6g} m along it from {names[-1]}")


def _floats(values) -> tuple:
    return tuple(float(v) + 0.0 for v in values)   # (+ 0.0: no -0)


def _fmt(values, spec: str = ".4g") -> str:
    return "(" + ", ".join(format(float(v) + 0.0, spec) for v in values) + ")"
