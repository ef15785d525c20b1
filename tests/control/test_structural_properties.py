"""The Table I analyzer (uam_control.analysis) against every row of Table I that a robot
file can describe, and against independent truth.

Truth: the paper's Table I and Sect. IV (integrability [41], linear controllability,
the CP-hinged flat outputs of Sect. VI); a Kalman rank worked out by hand for the
horizontal P_a R_u; the first integral of the R_u R_a arm derived here from its
closed-form inertia and checked along a simulated motion (PlanarChainModel's forward
dynamics, scipy's solve_ivp), and the P_a R_u's passive momentum, which must not be
conserved. Where a number of ours and a claim of the paper disagree, the test states it.
"""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from uam_common.robot_spec import load_robot
from uam_control.analysis.analyze_robot import main
from uam_control.analysis.designed_laws import LAW_RULES, LawRule
from uam_control.analysis.structural_properties import analyze, \
    table_one_label
from uam_control.models.planar_chain import PlanarChainModel

TABLE_ONE_DIR = Path(__file__).resolve().parents[2] / "config" / "robots" / "table_one"


def robot(name: str):
    """An installed robot (``pr``) or one of config/robots/table_one (``table_one/ru_ra``)."""
    if name.startswith("table_one/"):
        return load_robot(str(TABLE_ONE_DIR / f"{name.split('/', 1)[1]}.yaml"))
    return load_robot(name)


@functools.lru_cache(maxsize=None)
def properties(name: str, q_equilibrium: tuple | None = None):
    return analyze(robot(name), q_equilibrium)


def equilibrium(props, label: str):
    found = [e for e in props.equilibria if e.label == label]
    assert found, f"no equilibrium '{label}' in {[e.label for e in props.equilibria]}"
    return found[0]


# -- Table I, row by row ---------------------------------------------------------------
def test_r_u_r_a_without_gravity_is_completely_integrable_and_gets_no_law():
    p = properties("table_one/ru_ra")
    assert p.table_one_row == "R_u R_a"
    assert p.integrability.partly and p.integrability.completely
    assert p.integrability.passive_in_inertia < 1e-9      # q1 is cyclic
    assert p.integrability.curl == 0.0                    # one actuated coordinate
    assert p.equilibria[0].kalman_rank == 2
    assert p.designed_laws == {}
    assert "completely integrable" in p.reason and "submanifold" in p.reason


def test_r_a_r_u_without_gravity_is_neither_linearly_controllable_nor_integrable():
    p = properties("rr_horizontal")
    assert p.table_one_row == "R_a R_u"
    assert [e.kalman_rank for e in p.equilibria] == [2]   # < 4
    assert not p.integrability.partly and not p.integrability.completely
    assert p.integrability.passive_in_inertia > 0.1       # q2 appears in M
    assert "q2 appears in M" in p.integrability.summary
    assert p.designed_laws == {"regulate": "elbow_steering"}


@pytest.mark.parametrize("name, label, upright", [
    ("acrobot", "R_u R_a + gravity (Acrobot)", None),
    ("table_one/ru_ra_gravity", "R_u R_a + gravity (Acrobot)", None),
    ("pendubot", "R_a R_u + gravity (Pendubot)", (math.pi, 0.0)),
])
def test_the_acrobot_and_the_pendubot_are_linearly_controllable_hanging_and_upright(
        name, label, upright):
    hanging = properties(name)
    up = properties(name, upright) if upright else hanging
    assert hanging.table_one_row == label
    assert hanging.gravity_on_passive and hanging.passive_gravity_max > 0.1
    for props, which in ((hanging, "q1 hanging, q2 hanging"), (up, "q1 inverted, q2 inverted")):
        e = equilibrium(props, which)
        assert e.kalman_rank == 4 and e.linearly_controllable
        assert e.passive_gravity < 1e-12
        assert e.pbh_margin > 1e-5
    assert not hanging.integrability.partly
    assert "varies by" in hanging.integrability.summary
    if np.allclose(hanging.gravity, (9.81, 0.0)):
        assert hanging.designed_laws == {"regulate": "swingup"}
    else:   # the swing-up's convention is gravity along +x
        assert hanging.designed_laws == {} and "gravity along +x" in hanging.reason


def test_the_pendubots_equilibria_hold_its_actuated_shoulder_and_turn_the_passive_elbow():
    p = properties("pendubot", (math.pi, 0.0))
    assert [e.q for e in p.equilibria] == [(math.pi, math.pi), (math.pi, 0.0)]  # lower first
    assert all(e.effort[0] == pytest.approx(0.0, abs=1e-12) for e in p.equilibria)


@pytest.mark.parametrize("name", ["table_one/pu_ra", "table_one/pu_ra_gravity"])
def test_p_u_r_a_is_integrable_even_in_a_vertical_plane_with_its_slide_horizontal(name):
    p = properties(name)
    assert p.table_one_row.startswith("P_u R_a")
    assert not p.gravity_on_passive        # gravity does no work on a horizontal slide
    assert p.integrability.completely
    assert p.designed_laws == {}


def test_p_a_r_u_is_not_integrable_and_gets_iterative_steering():
    p = properties("pr")
    assert p.table_one_row == "P_a R_u"
    assert not p.integrability.partly
    assert p.equilibria[0].kalman_rank == 2
    assert p.designed_laws == {"regulate": "iterative_steering"}


def test_r_u_p_a_without_gravity_is_completely_integrable():
    p = properties("table_one/ru_pa")
    assert p.table_one_row == "R_u P_a"
    assert p.integrability.completely
    assert p.designed_laws == {}


def test_r_u_p_a_under_gravity_is_not_integrable_nor_linearly_controllable():
    # No Table I row. The slide runs along the passive link through its hinge, so moving it
    # exerts no torque on q1 (M_12 = 0) and, the link being vertical at every equilibrium,
    # changes no gravity torque (d g_1 / d q2 = 0): the linearized pendulum q1 is decoupled.
    p = properties("table_one/ru_pa_gravity")
    assert not p.integrability.partly
    assert [e.label for e in p.equilibria] == ["q1 hanging", "q1 inverted"]
    assert [e.kalman_rank for e in p.equilibria] == [2, 2]
    assert all(e.pbh_margin < 1e-12 for e in p.equilibria)


def test_r_a_p_u_is_not_integrable_and_no_law_is_designed_for_it():
    p = properties("table_one/ra_pu")
    assert p.table_one_row == "R_a P_u"
    assert not p.integrability.partly and p.integrability.passive_in_inertia > 0.1
    assert p.equilibria[0].kalman_rank == 2
    assert p.designed_laws == {} and "flat output" in p.reason


def test_r_a_p_u_under_gravity_is_linearly_controllable_with_its_link_horizontal():
    p = properties("table_one/ra_pu_gravity")
    assert p.gravity_on_passive and not p.integrability.partly
    (e,) = p.equilibria            # with q1 = 0 every slide position is an equilibrium
    assert e.label.startswith("any passive configuration") and e.kalman_rank == 4


def test_xy_a_r_u_is_not_linearly_controllable_without_gravity_and_has_the_cp_flat_output():
    p = properties("xyr")
    assert p.table_one_row == "(XY)_a R_u"
    assert [e.kalman_rank for e in p.equilibria] == [4]       # 2 n_a of 6
    assert not p.integrability.partly
    assert p.flat_output.cp_hinged and p.flat_output.n == 1
    assert p.flat_output.k == pytest.approx((2.0 / 3.0,))
    assert p.designed_laws == {"regulate": "dfl_tracking", "track": "dfl_tracking"}


def test_xy_a_r_u_under_gravity_is_linearly_controllable_hanging_and_inverted():
    p = properties("xyr_vertical")
    assert p.table_one_row == "(XY)_a R_u + gravity"
    assert [e.label for e in p.equilibria] == ["q3 hanging", "q3 inverted"]
    assert [e.q[2] for e in p.equilibria] == [-math.pi / 2, math.pi / 2]
    assert all(e.kalman_rank == 6 for e in p.equilibria)
    assert p.equilibria[0].effort == pytest.approx((0.0, 2 * 9.81))   # y lifts 2 kg
    assert p.designed_laws == {"regulate": "dfl_tracking", "track": "dfl_tracking"}


@pytest.mark.parametrize("name, n, k", [("xyrr", 2, (1.0, 2 / 3)), ("xyrrr", 3, (1.0, 1.0, 2 / 3))])
def test_the_cp_hinged_xy_a_nr_u_chains_have_the_last_links_cp_as_flat_output(name, n, k):
    p = properties(name)
    assert p.table_one_row == f"(XY)_a ({'RR' if n == 2 else '3R'})_u (CP_i hinged)"
    assert p.flat_output.cp_hinged and p.flat_output.n == n
    assert p.flat_output.k == pytest.approx(k)
    assert f"link q{2 + n}" in p.flat_output.description
    assert [e.kalman_rank for e in p.equilibria] == [4]       # no gravity: 2 n_a
    assert p.designed_laws == {"regulate": "dfl_tracking", "track": "dfl_tracking"}
    assert p.table_one() == ("open", "DFL [30], elementary maneuvers [45]", "open")


@pytest.mark.parametrize("name, n", [("xyrr_vertical", 2), ("xyrrr_vertical", 3)])
def test_the_cp_hinged_chains_under_gravity_are_linearly_controllable_at_every_equilibrium(
        name, n):
    # Table I's last row. For n = 3, m = 2 < n - m = 3: Sect. IV-B's necessary condition 1
    # ("m >= n - m") fails, yet the linearization is controllable (as for a cart with a
    # double pendulum): that condition is not necessary, the Kalman rank is full.
    p = properties(name)
    assert p.table_one_row.endswith("+ gravity (CP_i hinged)")
    assert len(p.equilibria) == 2 ** n                # each passive link up or down
    assert all(e.kalman_rank == 2 * (2 + n) for e in p.equilibria)
    assert all(e.pbh_margin > 1e-4 for e in p.equilibria)
    assert p.linearly_controllable and p.table_one()[0] == "linearly controllable"
    assert p.flat_output.n == n
    assert p.designed_laws == {"regulate": "dfl_tracking", "track": "dfl_tracking"}
    assert ("condition 1 fails" in p.report()) == (n == 3)


@pytest.mark.parametrize("name", ["pr", "rr_horizontal", "acrobot", "pendubot", "xyr",
                                  "xyr_vertical", "xyrr", "xyrr_vertical", "xyrrr",
                                  "xyrrr_vertical", "table_one/ru_ra", "table_one/pu_ra",
                                  "table_one/ru_pa", "table_one/ra_pu"])
def test_our_verdicts_agree_with_the_controllability_column_of_table_one(name):
    p = properties(name, (math.pi, 0.0) if name == "pendubot" else None)
    # Linear controllability at an equilibrium implies STLC there, so "not STLC" rows must
    # not be linearly controllable. The Acrobot's and the Pendubot's rows claim both
    # "linearly controllable" and "not STLC or STLCC [8]": we find (and test above) rank 4
    # at their hanging and upright equilibria, so their "not STLC" cannot hold there.
    claim = p.table_one()[0]
    assert ("integrable" in claim) == p.integrability.partly
    if "linearly controllable" in claim:
        assert p.linearly_controllable
    elif "not STLC" in claim:
        assert not p.linearly_controllable


# -- the robot as it is: faults, fully actuated, not CP-hinged ---------------------------
@pytest.mark.parametrize("name", ["pr_full", "rr_full", "rr_horizontal_full", "xyr_full",
                                  "xyrr_full", "xyrrr_full"])
def test_a_fully_actuated_robot_gets_computed_torque(name):
    p = properties(name)
    assert p.designed_laws == {"regulate": "computed_torque", "track": "computed_torque"}
    assert p.linearly_controllable and p.reason == ""


def test_xyrrr_full_without_its_three_hinge_actuators_is_the_cp_hinged_chain_with_dfl():
    p = analyze(load_robot("xyrrr_full").with_passive(["q3", "q4", "q5"]))
    assert p.table_one_row == "(XY)_a (3R)_u (CP_i hinged)"
    assert p.flat_output.k == properties("xyrrr").flat_output.k
    assert p.designed_laws == {"regulate": "dfl_tracking", "track": "dfl_tracking"}


def test_rr_horizontal_full_without_its_elbow_actuator_gets_elbow_steering():
    p = analyze(load_robot("rr_horizontal_full").with_passive(["q2"]))
    assert p.table_one_row == "R_a R_u"
    assert p.designed_laws == {"regulate": "elbow_steering"}


def test_a_chain_not_hinged_at_the_centre_of_percussion_gets_no_law_and_names_the_flat_output():
    spec = load_robot("xyrr")
    length = spec.link_length.copy()
    length[2] = 1.5                               # k3 = 1 m
    p = analyze(spec.with_changes(name="xyrr_off_cp", link_length=length))
    assert not p.flat_output.cp_hinged and p.designed_laws == {}
    assert "no flat output known" in p.reason and "k = 1 m" in p.reason
    assert p.table_one_row == "(XY)_a (RR)_u"


def test_the_labels_follow_table_one():
    assert table_one_label(load_robot("xyrr_full").with_passive(["q4"])) == "(XY)_a R_a R_u"
    assert table_one_label(load_robot("rr_full")) == "(RR)_a + gravity"
    assert analyze(load_robot("xyrr_full").with_passive(["q4"])).table_one()[1] == "DFL [23]"


def test_the_law_rules_are_one_table_of_law_rules():
    assert all(isinstance(rule, LawRule) for rule in LAW_RULES)
    assert [rule.name for rule in LAW_RULES][:2] == ["all joints actuated", "integrable"]


# -- independent checks ------------------------------------------------------------------
def test_the_kalman_rank_of_the_horizontal_p_a_r_u_by_hand():
    # M(q) = [[m1 + m2, -m2 d2 sin q2], [-m2 d2 sin q2, I2 + m2 d2^2]] = diag(2, 1.25) at
    # q = 0; no gravity, no friction: A = [[0, I], [0, 0]] (A^2 = 0), B = [0; M^-1 e1], so
    # [B, AB] = [e3/2, e1/2] has rank 2 = 2 n_a and every later block is zero.
    spec = load_robot("pr")
    m1, m2, d2, i2 = (*spec.link_mass, spec.link_com[1], spec.link_inertia[1])
    m = np.array([[m1 + m2, 0.0], [0.0, i2 + m2 * d2 ** 2]])
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 2)), np.zeros((2, 2))]])
    b = np.concatenate([np.zeros(2), np.linalg.solve(m, [1.0, 0.0])])[:, None]
    kalman = np.hstack([np.linalg.matrix_power(a, k) @ b for k in range(4)])
    assert np.linalg.matrix_rank(kalman) == 2
    e = properties("pr").equilibria[0]
    assert e.kalman_rank == 2
    # time-scaled by ||A|| = 1 and ||B|| = 0.5: singular values (1, 1, 0, 0)
    assert e.alpha == pytest.approx(1.0) and e.beta == pytest.approx(0.5)
    assert e.singular_values == pytest.approx((1.0, 1.0, 0.0, 0.0), abs=1e-12)
    assert np.allclose(PlanarChainModel.from_spec(spec).inertia([0.0, 0.0]), m)


def _simulate(spec, torque, q0, duration=3.0):
    model = PlanarChainModel.from_spec(spec)
    n, actuated = spec.n, np.asarray(spec.actuated)

    def f(t, x):
        tau = np.zeros(n)
        tau[actuated] = torque(t)
        return np.concatenate([x[n:], model.forward_dynamics(x[:n], x[n:], tau)])

    sol = solve_ivp(f, (0.0, duration), np.concatenate([q0, np.zeros(n)]), method="DOP853",
                    rtol=1e-11,
                    atol=1e-12, dense_output=True)
    assert sol.success
    return model, sol.sol(np.linspace(0.0, duration, 31)).T


def _random_torque(seed, scale):
    rng = np.random.default_rng(seed)
    amp, freq, phase = rng.uniform(0.3, 1.0, 3) * scale, rng.uniform(0.5, 3.0, 3), \
        rng.uniform(0, 2 * math.pi, 3)
    return lambda t: np.array([np.sum(amp * np.sin(freq * t + phase))])


def test_r_u_r_a_from_rest_keeps_q1_plus_its_integral_of_q2_constant():
    # Derived here: q1 passive and cyclic, p1 = m11(q2) q1' + m12(q2) q2' = 0 from rest with
    # m11 = I1 + I2 + m1 d1^2 + m2 (l1^2 + d2^2 + 2 l1 d2 cos q2), m12 = I2 + m2 (d2^2 +
    # l1 d2 cos q2), so q1 + F(q2) is constant, F(s) = integral_0^s m12/m11.
    spec = robot("table_one/ru_ra")
    (m1, m2), (d1, d2), (i1, i2), l1 = spec.link_mass, spec.link_com, spec.link_inertia, \
        spec.link_length[0]

    def m11(s):
        return i1 + i2 + m1 * d1 ** 2 + m2 * (l1 ** 2 + d2 ** 2 + 2 * l1 * d2 * math.cos(s))

    def m12(s):
        return i2 + m2 * (d2 ** 2 + l1 * d2 * math.cos(s))

    model, states = _simulate(spec, _random_torque(7, 2.0), [0.4, 0.3])
    assert np.allclose(model.inertia([0.3, 1.1])[0], [m11(1.1), m12(1.1)])
    q1, q2 = states[:, 0], states[:, 1]
    assert np.ptp(q2) > 1.0 and np.ptp(q1) > 0.2           # it did move
    invariant = [a + quad(lambda s: m12(s) / m11(s), 0.0, b, epsabs=1e-13)[0]
                 for a, b in zip(q1, q2)]
    assert np.ptp(invariant) < 1e-8


def test_p_a_r_u_does_not_conserve_its_passive_momentum():
    # (from q2 = 0.7: at q2 = 0 a force along the link leaves it at rest)
    model, states = _simulate(load_robot("pr"), _random_torque(11, 3.0), [0.0, 0.7])
    p_u = [model.inertia(x[:2])[1] @ x[2:] for x in states]
    assert np.ptp(p_u) > 0.05


# -- the executable ----------------------------------------------------------------------
def test_analyze_robot_prints_the_report_of_each_robot(capsys):
    assert main(["pr", str(TABLE_ONE_DIR / "ru_ra.yaml")]) == 0
    out = capsys.readouterr().out
    assert "pr: P_a R_u" in out and "ru_ra: R_u R_a" in out
    assert "Kalman rank 2 of 4" in out and "set-point regulation: iterative_steering" in out
    assert "completely integrable" in out


def test_analyze_robot_prints_json_and_applies_passive_joints(capsys):
    assert main(["rr_horizontal_full", "--passive", "q2", "--json"]) == 0
    (data,) = json.loads(capsys.readouterr().out)
    assert data["table_one_row"] == "R_a R_u"
    assert data["designed_laws"] == {"regulate": "elbow_steering"}
    assert data["equilibria"][0]["kalman_rank"] == 2
    assert data["linearly_controllable"] is False


def test_analyze_robot_rejects_a_bad_robot_file_naming_the_field(tmp_path, capsys):
    text = (TABLE_ONE_DIR / "ru_ra.yaml").read_text().replace("link_com: [0.5, 0.5]",
                                                                "link_com: [0.5, 0.0]")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    assert main([str(bad)]) == 2
    assert "robot.link_com" in capsys.readouterr().err
    assert main(["pr", "--passive", "q9"]) == 2
    assert "q9" in capsys.readouterr().err
