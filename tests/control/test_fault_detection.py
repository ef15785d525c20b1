"""Actuator fault detection and isolation from momentum residuals, closed loop.

The plant is the MuJoCo simulator (SimEngine at 1 kHz, efforts held over each
step) with faults injected through its own fault model; the detector sees only
measured q, qdot (optionally noisy) and the commanded efforts. The robot
tracks a smooth reference with a small computed-torque loop written here on
the controller's MuJoCoModel (the production law is elsewhere); a fault is
only observable while the command on the failed joint is nonzero, so the
reference keeps every joint moving.

Defaults under test (FaultDetectionSettings): K = 50 1/s, thresholds from the model
(+-10 % on every mass and inertia, 0.05 of viscous friction) and the sensor noise the
supervisor is told of (here the noise the run adds), persistence 5 samples,
classification window 20 ms. Measured numbers are printed with -s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.lib.stride_tricks import sliding_window_view

from uam_common.parameters import ParameterError
from uam_control.faults.fault_detection import KINDS, FaultDetector, FaultReport
from uam_control.faults.fault_monitor import FaultMonitor
from uam_control.faults.fault_settings import (FAULT_DETECTION_PARAMETERS, FaultDetectionSettings,
                                               fault_settings_from)
from uam_sim.mujoco_model import MuJoCoModel
from uam_sim.engine import SimEngine
from uam_common.robot_spec import load_robot

pytestmark = pytest.mark.timeout(120)

NOISE = (1e-4, 1e-3)   # position (m or rad) and velocity (m/s or rad/s) noise, std


def reference(structure, t):
    """Smooth periodic reference (q, qdot, qddot); large efforts on every joint."""
    if structure == "pr":
        w = 2 * np.pi * np.array([0.4, 0.5])
        amp, phase = np.array([0.3, 1.0]), np.array([0.0, 0.3])
    else:
        w = 2 * np.pi * np.array([0.3, 0.35, 0.4, 0.5])
        amp, phase = np.array([0.4, 0.3, 0.8, 0.8]), np.array([0.0, 1.0, -0.94, -1.5])
    s, c = np.sin(w * t + phase), np.cos(w * t + phase)
    return amp * s, amp * w * c, -amp * w * w * s


def scaled(spec, mass, inertia):
    return spec.with_changes(link_mass=spec.link_mass * np.asarray(mass),
                             link_inertia=spec.link_inertia * np.asarray(inertia))


def run(name, duration, faults=(), noise=(0.0, 0.0), plant=None, config=None, seed=0,
        kp=100.0, kd=20.0, belief=None):
    """Computed-torque tracking on the nominal model; the plant may differ.

    Returns (reports, monitor, trace) with trace = (t, |r|, thresholds, commands,
    applied) arrays per sample.
    """
    spec = load_robot(name)
    n = spec.n
    engine = SimEngine(plant if plant is not None else spec)
    q0, v0, _ = reference(spec.structure, 0.0)
    engine.reset(q0, v0)
    for fault in faults:
        engine.inject_fault(*fault)
    model = MuJoCoModel(spec)
    if config is None and noise != (0.0, 0.0):
        config = told_noise(noise)
    monitor = FaultMonitor(spec, config)
    rng = np.random.default_rng(seed)

    def measure():
        return (engine.q + noise[0] * rng.standard_normal(n),
                engine.qdot + noise[1] * rng.standard_normal(n))

    q, v = measure()
    monitor.update(engine.time, q, v, np.zeros(n))
    reports, ts, rs, ths, us, aps = [], [], [], [], [], []
    for _ in range(int(round(duration / engine.physics_dt))):
        if belief is not None and engine.time >= belief[0] - 1e-9:
            # (as after a report saying so: the monitor now expects that of the joint)
            _, joint, gain, stuck = belief
            monitor.delivered_gain[joint], monitor.stuck_effort[joint] = gain, stuck
            monitor.detector.rearm(joint)
            belief = None
        qd, vd, ad = reference(spec.structure, engine.time)
        a = ad + kd * (vd - v) + kp * (qd - q)
        u = model.inertia(q) @ a + model.bias(q, v)
        u = np.where(spec.actuated, np.clip(u, -spec.effort_limit, spec.effort_limit), 0.0)
        engine.set_command(u)
        aps.append(engine.applied_effort)
        engine.step()
        q, v = measure()
        reports += monitor.update(engine.time, q, v, u)
        ts.append(engine.time)
        rs.append(np.abs(monitor.residual))
        ths.append(monitor.thresholds)
        us.append(u)
    trace = tuple(np.array(x) for x in (ts, rs, ths, us, aps))
    return reports, monitor, trace


def told_noise(noise, **changes):
    """Default settings, told the sensor noise ``(position, velocity)`` std."""
    return FaultDetectionSettings(position_noise=noise[0], velocity_noise=noise[1], **changes)


def utilisation(trace, until, persistence=5):
    """Max over t < until of the persistent residual (min over `persistence`
    consecutive samples) divided by its threshold, per joint: < 1 means no alarm;
    1 / utilisation is the margin."""
    t, r, th = trace[0], trace[1], trace[2]
    k = np.searchsorted(t, until)
    run_min = sliding_window_view(r[:k], (persistence, 1)).min(axis=(2, 3))
    return (run_min / th[persistence - 1:k]).max(axis=0)


# ------------------------------------------------------------------ torque loss
@pytest.mark.parametrize("noise", [(0.0, 0.0), NOISE], ids=["exact", "noisy"])
def test_torque_loss_on_q2_is_detected_within_50ms_isolated_to_q2_and_reported_once(noise):
    reports, monitor, trace = run("pr_full", 2.0, faults=[("q2", "torque_loss", 0.0, 1.0)],
                                  noise=noise)
    assert len(reports) == 1, reports  # one report, although q2 stays failed for 1 s more
    rep = reports[0]
    print(f"\ntorque loss q2 ({'noisy' if noise[0] else 'exact'}): onset {rep.onset_time:.3f}, "
          f"detected +{(rep.detection_time - 1) * 1e3:.0f} ms, isolated "
          f"+{(rep.isolation_time - 1) * 1e3:.0f} ms, |r| {rep.residual:.2f} > "
          f"{rep.threshold:.2f}, delivered {rep.delivered_fraction:.3f}")
    assert isinstance(rep, FaultReport)
    assert (rep.joint, rep.joint_name, rep.kind) == (1, "q2", "torque_loss")
    assert 1.0 < rep.detection_time < 1.05
    assert rep.isolation_time < 1.05
    assert abs(rep.onset_time - 1.0) <= 0.003
    assert abs(rep.delivered_fraction) < 0.1
    assert abs(rep.residual) > rep.threshold > 0.0
    assert rep.model_consistent and monitor.detector.isolated == ["q2"]
    assert not monitor.detector.model_mismatch
    # q1 never came near its threshold
    assert utilisation(trace, 2.0)[0] < 0.5


# -------------------------------------------- false alarms: noise, model mismatch
MISMATCH = {
    "exact": (None, (0.0, 0.0)),
    "noise": (None, NOISE),
    "+10%": (([1.1, 1.1], [1.1, 1.1]), NOISE),
    "-10%": (([0.9, 0.9], [0.9, 0.9]), NOISE),
    "mixed": (([0.9, 1.1], [1.1, 1.1]), NOISE),     # m1 -10 %, m2 +10 %, I2 +10 %
    "mixed2": (([1.1, 0.9], [0.9, 0.9]), NOISE),
}


@pytest.mark.parametrize("case", list(MISMATCH))
def test_no_false_alarm_over_10s_then_torque_loss_still_detected(case):
    scale, noise = MISMATCH[case]
    spec = load_robot("pr_full")
    plant = None if scale is None else scaled(spec, *scale)
    onset = 11.0
    reports, monitor, trace = run("pr_full", onset + 0.3, plant=plant, noise=noise,
                                  faults=[("q2", "torque_loss", 0.0, onset)], seed=3)
    use = utilisation(trace, onset)
    rep = reports[0] if reports else None
    print(f"\n{case}: max persistent |r|/threshold over {onset:.0f} s without fault "
          f"{use.round(2)} (margin x{(1 / use.max()):.1f}); "
          + (f"torque loss detected +{(rep.detection_time - onset) * 1e3:.0f} ms, "
             f"{rep.kind}, delivered {rep.delivered_fraction:.2f}" if rep else "not detected"))
    assert all(r.detection_time >= onset for r in reports), reports  # no false alarm
    assert np.all(use < 0.7)  # a margin of at least 1.4 against noise and mismatch
    assert len(reports) == 1 and reports[0].joint_name == "q2"
    assert reports[0].kind == "torque_loss"
    assert reports[0].detection_time - onset < 0.05


# ---------------------------------------------------------- partial and stuck
@pytest.mark.parametrize("noise", [(0.0, 0.0), NOISE], ids=["exact", "noisy"])
def test_partial_fault_is_detected_and_its_delivered_fraction_estimated(noise):
    reports, _, _ = run("pr_full", 1.5, faults=[("q2", "partial", 0.5, 1.0)], noise=noise)
    assert len(reports) == 1
    rep = reports[0]
    print(f"\npartial 0.5: detected +{(rep.detection_time - 1) * 1e3:.0f} ms, kind {rep.kind},"
          f" delivered {rep.delivered_fraction:.3f}")
    assert rep.joint_name == "q2" and rep.kind == "partial"
    assert rep.delivered_fraction == pytest.approx(0.5, abs=0.05)
    assert rep.detection_time - 1.0 < 0.05
    assert math.isnan(rep.stuck_effort)


@pytest.mark.parametrize("scale", [None, ([1.1, 1.1], [1.1, 1.1])], ids=["exact", "+10%"])
def test_partial_fraction_estimate_under_mismatch_is_biased_by_about_the_mismatch(scale):
    spec = load_robot("pr_full")
    plant = None if scale is None else scaled(spec, *scale)
    reports, _, _ = run("pr_full", 1.5, faults=[("q2", "partial", 0.5, 1.0)], noise=NOISE,
                        plant=plant)
    assert len(reports) == 1 and reports[0].kind == "partial"
    assert reports[0].delivered_fraction == pytest.approx(0.5, abs=0.1)


@pytest.mark.parametrize("noise", [(0.0, 0.0), NOISE], ids=["exact", "noisy"])
def test_stuck_fault_is_detected_and_its_stuck_effort_estimated(noise):
    reports, _, trace = run("pr_full", 1.5, faults=[("q2", "stuck", 0.0, 1.0)], noise=noise)
    t, applied = trace[0], trace[4]
    stuck_at = applied[np.searchsorted(t, 1.0 + 1e-9), 1]   # held over [1.0, 1.001]
    assert np.all(applied[t > 1.0, 1] == stuck_at)
    assert len(reports) == 1
    rep = reports[0]
    print(f"\nstuck at {stuck_at:.3f}: detected +{(rep.detection_time - 1) * 1e3:.0f} ms, "
          f"isolated +{(rep.isolation_time - 1) * 1e3:.0f} ms, kind {rep.kind}, "
          f"stuck effort {rep.stuck_effort:.3f}, onset {rep.onset_time:.3f}")
    assert rep.joint_name == "q2" and rep.kind == "stuck"
    assert rep.stuck_effort == pytest.approx(stuck_at, abs=0.1)
    assert math.isnan(rep.delivered_fraction)
    # A stuck actuator shows only once the command has moved away from its value.
    assert rep.detection_time - 1.0 < 0.1
    assert abs(rep.onset_time - 1.0) < 0.03


# ----------------------------------------------------------------- XYRR, two faults
def test_xyrr_losing_both_distal_actuators_isolates_q3_and_q4():
    faults = [("q3", "torque_loss", 0.0, 1.0), ("q4", "torque_loss", 0.0, 1.0)]
    reports, monitor, trace = run("xyrr_full", 1.4, faults=faults, noise=NOISE)
    got = {r.joint_name: r for r in reports}
    print("\nxyrr q3+q4 loss: " + ", ".join(
        f"{r.joint_name} {r.kind} +{(r.detection_time - 1) * 1e3:.0f} ms "
        f"(isolated +{(r.isolation_time - 1) * 1e3:.0f} ms)" for r in reports))
    assert set(got) == {"q3", "q4"} and len(reports) == 2
    for r in reports:
        assert r.kind == "torque_loss" and r.detection_time - 1.0 < 0.05
    assert utilisation(trace, 1.4)[:2].max() < 0.5   # x, y untouched


def test_xyrr_no_false_alarm_with_noise_and_mismatch():
    spec = load_robot("xyrr_full")
    plant = scaled(spec, np.full(4, 0.9), np.full(4, 0.9))
    reports, _, trace = run("xyrr_full", 5.0, noise=NOISE, plant=plant, seed=5)
    use = utilisation(trace, 5.0)
    print(f"\nxyrr -10% + noise: max persistent |r|/threshold {use.round(2)}")
    assert reports == [] and np.all(use < 0.7)


# ------------------------------------------------------ passive joints: consistency
def pr_underactuated_run(plant_friction, config=None, fault_at=None, duration=3.0):
    """pr (q2 passive) under a PD on q1; the plant may have friction the model has not."""
    spec = load_robot("pr")
    engine = SimEngine(spec, friction=plant_friction)
    engine.reset([0.0, 0.5], [0.0, 0.0])
    if fault_at is not None:
        engine.inject_fault("q1", "torque_loss", at_time=fault_at)
    monitor = FaultMonitor(spec, config)
    monitor.update(engine.time, engine.q, engine.qdot, np.zeros(2))
    reports = []
    for _ in range(int(round(duration / engine.physics_dt))):
        t = engine.time
        q1d, v1d = 0.5 * math.sin(3.0 * t), 1.5 * math.cos(3.0 * t)
        u = np.array([40.0 * (q1d - engine.q[0]) + 10.0 * (v1d - engine.qdot[0]), 0.0])
        engine.set_command(u)
        engine.step()
        reports += monitor.update(engine.time, engine.q, engine.qdot, u)
    return reports, monitor


def test_passive_joint_residual_checks_the_model_and_never_reports_a_fault():
    # Exact model: neither the passive nor the actuated residual moves.
    reports, monitor = pr_underactuated_run(None)
    assert reports == [] and not monitor.detector.model_mismatch
    # Unknown viscous friction on the passive joint: r2 = -b2 q2' (filtered).
    reports, monitor = pr_underactuated_run([0.0, 2.0])
    det = monitor.detector
    print(f"\npassive friction 2 N m s: mismatch flagged at {det.model_mismatch_time:.3f} s")
    assert reports == []                       # a passive joint cannot fail
    assert det.model_mismatch and det.mismatch_joints == ["q2"]


@pytest.mark.parametrize("inhibit", [False, True])
def test_actuator_fault_under_a_flagged_model_mismatch_follows_the_policy(inhibit):
    config = FaultDetectionSettings(inhibit_on_mismatch=inhibit)
    reports, monitor = pr_underactuated_run([0.0, 2.0], config=config, fault_at=2.0)
    assert monitor.detector.model_mismatch
    if inhibit:
        assert reports == [] and monitor.detector.pending == ["q1"]
    else:
        assert [r.joint_name for r in reports] == ["q1"]
        assert reports[0].model_consistent is False
        assert "mismatch" in reports[0].message()


# ------------------------------------------------------------ detector mechanics
def test_persistence_rejects_short_spikes_and_saturation_is_not_a_fault():
    det = FaultDetector(["a", "b"], [True, True], FaultDetectionSettings(persistence=5))
    t = 0.0
    for k in range(100):
        t += 1e-3
        spike = 10.0 if 20 <= k < 24 else 0.0            # 4 samples: below persistence
        assert det.update(t, [spike, 0.0], [1.0, 1.0]) == []
    assert det.pending == [] and det.reports == []
    for k in range(5):
        t += 1e-3
        det.update(t, [10.0, 0.0], [1.0, 1.0])
    assert det.pending == ["a"]
    # Commands beyond the actuator limit are clipped as the simulator clips them.
    spec = load_robot("pr_full")
    engine = SimEngine(spec)
    monitor = FaultMonitor(spec)
    monitor.update(0.0, engine.q, engine.qdot, np.zeros(2))
    u = np.array([250.0, -80.0])                        # limits 100 N, 50 N m
    engine.set_command(u)
    for _ in range(300):
        engine.step()
        assert monitor.update(engine.time, engine.q, engine.qdot, u) == []
    assert np.abs(monitor.residual).max() < 1e-4


def test_configuration_from_parameters_and_validation_names_the_field():
    names = {p.name for p in FAULT_DETECTION_PARAMETERS}
    default = FaultDetectionSettings()
    for spec in FAULT_DETECTION_PARAMETERS:
        field = spec.name.split(".", 1)[1]
        if hasattr(default, field):
            value = getattr(default, field)
            assert (list(value) if isinstance(value, tuple) else value) == spec.default, spec.name
    config, _ = fault_settings_from(
        {"fault_detection.friction_uncertainty": [0.4, 0.6], "fault_detection.persistence": 3,
         "robot": "pr_full"})
    assert dict(config.checked(["a", "b"]).per_joint("friction_uncertainty", ["a", "b"])) == \
        {"a": 0.4, "b": 0.6}
    assert "fault_detection.gain" in names and set(KINDS) == {"unknown", "torque_loss",
                                                              "partial", "stuck"}
    with pytest.raises(ParameterError, match="fault_detection.bogus") as error:
        fault_settings_from({"fault_detection.bogus": 1})
    assert error.value.name == "fault_detection.bogus"
    bad = [("friction_uncertainty", [0.5, 0.5, 0.5]), ("friction_uncertainty", -0.1),
           ("gain", -1.0), ("mass_uncertainty", 1.5), ("velocity_noise", math.nan),
           ("noise_sigmas", 0.5), ("threshold_floor", 0.0), ("persistence", 0),
           ("classification_window", -1.0), ("onset_band", 0.0), ("stuck_ratio", 2.0)]
    for field, value in bad:
        with pytest.raises(ValueError, match=f"^{field}"):
            FaultDetectionSettings(**{field: value}).checked(["a", "b"])


# ----------------------------------------------- a joint that carries little effort
def test_a_fault_on_a_joint_asked_for_nothing_is_isolated_once_its_effort_is_demanded():
    # Joint a loses its actuator at 0.3 s while commanded 0 (nothing to see: the
    # residual is the effort not delivered); its effort is demanded from 0.5 s on.
    det = FaultDetector(["a", "b"], [True, True])
    dt, a = 1e-3, math.exp(-det.gain[0] * 1e-3)
    r, reports, unchecked_at = 0.0, [], {}
    for k in range(1, 701):
        t = k * dt
        u = np.array([0.0 if t < 0.5 else 2.0, 1.0])
        delivered = 0.0 if t >= 0.3 else u[0]
        r = a * r + (1.0 - a) * (delivered - u[0])
        reports += det.update(t, [r, 0.0], u, bound=0.1 * np.abs(u), noise=[0.002, 0.002])
        unchecked_at[round(t, 3)] = det.unchecked
    assert unchecked_at[0.4] == ["a"] and unchecked_at[0.6] == []
    (report,) = reports
    assert report.joint_name == "a" and report.kind == "torque_loss"
    assert 0.5 <= report.demanded_time < 0.51 and 0.5 <= report.detection_time < 0.52
    assert report.waited_for_demand
    assert "may have struck earlier" in report.message()
    # The same loss while its effort is demanded: no such caveat.
    det = FaultDetector(["a", "b"], [True, True])
    r, reports = 0.0, []
    for k in range(1, 701):
        t = k * dt
        u = np.array([2.0, 1.0])
        r = a * r + (1.0 - a) * ((0.0 if t >= 0.3 else u[0]) - u[0])
        reports += det.update(t, [r, 0.0], u, bound=0.1 * np.abs(u), noise=[0.002, 0.002])
    (report,) = reports
    assert abs(report.onset_time - 0.3) < 0.003 and not report.waited_for_demand
    assert "earlier" not in report.message()


def test_no_experiment_file_tunes_the_detector():
    # The thresholds come from the model and the sensors: every file runs the defaults.
    import yaml
    from conftest import REPO
    for path in sorted((REPO / "config" / "experiments").glob("*.yaml")):
        section = (yaml.safe_load(path.read_text()).get("supervisor_node") or {})
        params = section.get("ros__parameters", {}) or {}
        # flat (fault_detection.x) or nested (fault_detection: {x: ...}) spellings
        tuned = [k for k in params if k.split(".")[0] == "fault_detection"]
        assert tuned == [], f"{path.name} sets {tuned}"



# ------------------------------------------- a reported joint is checked again
@pytest.mark.parametrize("case", ["partial believed 0.3", "stuck believed lost",
                                  "stuck believed at 0"])
def test_a_misjudged_report_is_reported_again_with_the_absolute_estimate(case):
    # From t = 1 s the monitor believes what a (wrong) first report said; the plant's
    # actuator does something else: the re-check reports what it really does.
    fault, belief = {
        "partial believed 0.3": (("q2", "partial", 0.5, 1.0), (1.0, 1, 0.3, math.nan)),
        "stuck believed lost": (("q2", "stuck", 0.0, 1.0), (1.0, 1, 0.0, math.nan)),
        "stuck believed at 0": (("q2", "stuck", 0.0, 1.0), (1.0, 1, 0.0, 0.0)),
    }[case]
    reports, monitor, trace = run("pr_full", 1.6, faults=[fault], belief=belief)
    t, applied = trace[0], trace[4]
    assert reports and {r.joint_name for r in reports} == {"q2"}, reports
    last = reports[-1]
    print(f"\n{case}: " + "; ".join(r.message() for r in reports))
    if fault[1] == "partial":
        assert last.kind == "partial"
        assert last.delivered_fraction == pytest.approx(0.5, abs=0.05)
        assert monitor.delivered_gain[1] == pytest.approx(0.5, abs=0.05)
    else:
        stuck_at = applied[np.searchsorted(t, 1.0 + 1e-9), 1]
        assert last.kind == "stuck"
        assert last.stuck_effort == pytest.approx(stuck_at, abs=0.1)
        assert monitor.stuck_effort[1] == pytest.approx(stuck_at, abs=0.1)
    assert "q2" not in monitor.detector.unchecked    # a reported joint is not "unchecked"


def test_a_joint_driven_into_its_end_stop_is_not_taken_for_a_failed_actuator():
    # x runs into its +20 m stop: the stop's force is in x's residual, no actuator's.
    spec = load_robot("xyrr_full")
    engine = SimEngine(spec)
    engine.reset([19.5, 0.0, 0.0, 0.0], [2.0, 0.0, 0.0, 0.0])
    monitor = FaultMonitor(spec)
    monitor.update(engine.time, engine.q, engine.qdot, np.zeros(4))
    u = np.array([20.0, 0.0, 0.0, 0.0])
    reports, peak = [], 0.0
    for _ in range(1500):
        engine.set_command(u)
        engine.step()
        reports += monitor.update(engine.time, engine.q, engine.qdot, u)
        peak = max(peak, abs(monitor.residual[0]))
    assert engine.q[0] > 19.9 and peak > 5.0       # it did hit the stop, hard
    assert reports == [], [r.message() for r in reports]


def test_the_first_sample_after_a_start_is_judged_against_its_filtered_bound():
    # The first residual sample after the observer starts already covers an interval: a
    # bound given for it (e.g. a command step the plant may apply one period late) must
    # count as it does for every later sample, filtered with the residual's gain.
    det = FaultDetector(["a", "b"], [True, True])
    dt, bound = 1e-3, np.array([38.0, 0.0])
    a = math.exp(-det.gain[0] * dt)
    det.update(dt, [(1.0 - a) * 57.0, 0.0], [-57.0, 0.0], bound, interval=dt)
    margin = det.settings.bound_margin
    assert det.thresholds[0] == pytest.approx(det.settings.threshold_floor +
                                              margin * (1.0 - a) * 38.0)
    assert det.thresholds[0] > (1.0 - a) * 57.0
    # without the interval there is nothing to filter over: the floor alone
    det.restart()
    det.update(dt, [(1.0 - a) * 57.0, 0.0], [-57.0, 0.0], bound)
    assert det.thresholds[0] == pytest.approx(det.settings.threshold_floor)
