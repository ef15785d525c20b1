"""The floors of a run, how far they moved, every figure as a ratio to them, and the table.

Figures of one machine cannot be compared with another's without the floors of the same
run: a machine that runs Python and MuJoCo 3x slower moves every figure by about 3x. So
``bench/run_all.py`` measures the floors (``bench/floors.py``) at the start and again at the
end of a run, and this module (no ROS, no MuJoCo: it only reads the results dict)

* flattens each floor measurement into a few numbers (:func:`floor_values`),
* compares start and end (:func:`spread`): a floor that moved by more than
  :data:`SPREAD_LIMIT` means the machine was not steady during the run, and says so,
* quotes every figure as a ratio to the floors of the run that measured it
  (:func:`ratios`, stored as ``results["ratios"]``) -- the mean of the start and end floors
  where both exist; a section rerun with ``--only`` uses the floors measured around that
  rerun (``results["reruns"][SECTION]``), or says that its floors are not of the same run,
* prints the table (:func:`print_table`).

Ratios (dimensionless):

* compute per tick: ``p50 / python floor`` (the floor is one iteration of a fixed
  pure-Python + small-numpy loop, see ``floors.python_floor``), and in ``mj_step``s of the
  pr model (a C floor: a tick that grows against it is Python's doing);
* offline runner: real-time factor over the MuJoCo floor's real-time factor (steps/s of
  ``mj_step`` / 1000), and the wall time per 1 ms step in Python floors;
* lockstep: steps/s over the ping-pong floor of the same executor (1 / RTT p50);
* realtime 1 kHz: latency p50 / ping-pong p50 and p99 / ping-pong p99 of the same executor,
  with the on-time fraction and the floors beside them.
"""

from __future__ import annotations

import copy
import json
import math

#: a floor that moved by more than this fraction between the start and the end of a run
#: means the machine was not steady
SPREAD_LIMIT = 0.15

#: the floor values whose start/end change decides whether the machine was steady
#: (p99s are reported but too noisy to judge by)
STEADY_KEYS = ("mujoco_pr_steps_per_s", "mujoco_xyrr_steps_per_s",
               "ping_pong_single_p50_us", "ping_pong_events_p50_us", "python_tick_us")

LABELS = {
    "mujoco_pr_steps_per_s": "MuJoCo step pr (steps/s)",
    "mujoco_xyrr_steps_per_s": "MuJoCo step xyrr (steps/s)",
    "ping_pong_single_p50_us": "ping-pong single p50 (us)",
    "ping_pong_single_p99_us": "ping-pong single p99 (us)",
    "ping_pong_events_p50_us": "ping-pong events p50 (us)",
    "ping_pong_events_p99_us": "ping-pong events p99 (us)",
    "python_tick_us": "Python floor (us/iteration)",
}


def _number(x):
    """x as a finite float, or None."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _ok(section) -> bool:
    return isinstance(section, dict) and "error" not in section


def floor_values(floors) -> dict:
    """The floors of one measurement as ``{name: value}`` (names of :data:`LABELS`); parts
    that are missing or failed are left out."""
    out = {}
    if not _ok(floors):
        return out
    mujoco = floors.get("mujoco_steps_per_second") or {}
    for robot in ("pr", "xyrr"):
        v = _number(mujoco.get(robot)) if isinstance(mujoco, dict) else None
        if v:
            out[f"mujoco_{robot}_steps_per_s"] = v
    pingpong = floors.get("ping_pong_us") or {}
    for executor, stats in (pingpong.items() if isinstance(pingpong, dict) else ()):
        if not _ok(stats):
            continue
        for q in ("p50", "p99"):
            v = _number(stats.get(q))
            if v:
                out[f"ping_pong_{executor}_{q}_us"] = v
    python = floors.get("python_floor_us")
    if _ok(python):
        v = _number(python.get("tick_us"))
        if v:
            out["python_tick_us"] = v
    return out


def spread(start, end, limit: float = SPREAD_LIMIT) -> dict:
    """How far the floors moved from ``start`` to ``end`` (floor dicts as measured)."""
    a, b = floor_values(start), floor_values(end)
    change = {k: b[k] / a[k] - 1.0 for k in a if k in b}
    judged = {k: v for k, v in change.items() if k in STEADY_KEYS}
    out = {"relative_change": change, "limit": limit, "judged_on": sorted(judged)}
    if not judged:
        out.update(steady=None, max_abs_change=None, worst=None,
                   warning="floors not measured at both the start and the end: "
                           "whether the machine was steady is unknown")
        return out
    worst = max(judged, key=lambda k: abs(judged[k]))
    steady = abs(judged[worst]) <= limit
    out.update(steady=steady, max_abs_change=abs(judged[worst]), worst=worst, warning=None)
    if not steady:
        out["warning"] = (f"FLOORS MOVED: {LABELS.get(worst, worst)} changed by "
                          f"{100 * judged[worst]:+.0f} % between the start and the end of the "
                          f"run (limit {100 * limit:.0f} %): the machine was not steady, and "
                          f"the figures of this run cannot be compared with other runs'")
    return out


def reference(start, end) -> dict:
    """The floor values the ratios use: the mean of start and end where both exist."""
    a, b = floor_values(start), floor_values(end)
    return {k: (a[k] + b[k]) / 2.0 if k in b else a[k] for k in a} | \
        {k: v for k, v in b.items() if k not in a}


def run_floors(results: dict, section: str | None = None) -> dict:
    """The floors of the run that measured ``section`` (None: the main run):
    ``{"start", "end", "spread", "values", "origin", "same_run"}``."""
    rerun = (results.get("reruns") or {}).get(section) if section else None
    if rerun is not None and ("floors" in rerun or "floors_end" in rerun):
        holder, origin, same = rerun, f"rerun of {rerun.get('date', '?')}", True
    elif rerun is not None:
        holder, same = results, False
        origin = (f"main run of {results.get('date', '?')}, NOT the same run (the section "
                  f"was rerun on {rerun.get('date', '?')} without floors of its own)")
    else:
        holder, origin, same = results, f"same run, {results.get('date', '?')}", True
    start, end = holder.get("floors"), holder.get("floors_end")
    return {"start": start, "end": end, "spread": spread(start, end),
            "values": reference(start, end), "origin": origin, "same_run": same}


def _ratio(x, floor):
    x, floor = _number(x), _number(floor)
    return None if x is None or not floor else x / floor


def _section_ratios(name: str, data, f: dict) -> dict | None:
    if not _ok(data):
        return None
    out = {}
    if name == "compute_time_per_tick_us":
        for law, s in data.items():
            if not _ok(s):
                continue
            mj_step_us = _ratio(1e6, f.get("mujoco_pr_steps_per_s"))
            out[law] = {f"{q}_in_python_floors": _ratio(s.get(q), f.get("python_tick_us"))
                        for q in ("p50", "p99")} | \
                {f"{q}_in_mujoco_pr_steps": _ratio(s.get(q), mj_step_us) for q in ("p50", "p99")}
    elif name == "offline_runner_pr_setpoint":
        mujoco_rtf = _ratio(f.get("mujoco_pr_steps_per_s"), 1000.0)  # 1 ms steps
        for label, x in data.items():
            if not _ok(x) or "realtime_factor" not in x:
                continue
            sim, wall = _number(x.get("sim_s")), _number(x.get("wall_s"))
            step_us = 1e3 * wall / sim if sim and wall is not None else None
            out[label] = {"realtime_factor_over_mujoco_floor":
                          _ratio(x.get("realtime_factor"), mujoco_rtf),
                          "step_wall_time_in_python_floors":
                          _ratio(step_us, f.get("python_tick_us"))}
        out["mujoco_floor_realtime_factor"] = mujoco_rtf
    elif name == "lockstep_pr_setpoint":
        for key, x in data.items():
            if not _ok(x):
                continue
            rtt = f.get(f"ping_pong_{x.get('executor')}_p50_us")
            floor = 1e6 / rtt if rtt else None
            out[key] = {"ping_pong_floor_steps_per_s": floor,
                        "steps_per_second_over_ping_pong_floor":
                        _ratio(x.get("steps_per_second"), floor)}
    elif name == "realtime_1khz":
        for key, x in data.items():
            if not _ok(x):
                continue
            e, lat = x.get("executor"), x.get("latency_us") or {}
            p50, p99 = f.get(f"ping_pong_{e}_p50_us"), f.get(f"ping_pong_{e}_p99_us")
            out[key] = {"on_time_fraction": x.get("on_time_fraction"),
                        "latency_p50_over_ping_pong_p50": _ratio(lat.get("p50"), p50),
                        "latency_p99_over_ping_pong_p99": _ratio(lat.get("p99"), p99),
                        "floors_beside": {"ping_pong_p50_us": p50, "ping_pong_p99_us": p99,
                                          "python_tick_us": f.get("python_tick_us")}}
    else:
        return None
    return out


RATIO_SECTIONS = ("compute_time_per_tick_us", "offline_runner_pr_setpoint",
                  "lockstep_pr_setpoint", "realtime_1khz")


def ratios(results: dict) -> dict:
    """Every speed figure of ``results`` over the floors of the run that measured it."""
    out = {"floors_used": {}}
    for name in RATIO_SECTIONS:
        if name not in results:
            continue
        f = run_floors(results, name)
        section = _section_ratios(name, results[name], f["values"])
        if section is None:
            continue
        out[name] = section
        out["floors_used"][name] = {"origin": f["origin"], "same_run": f["same_run"],
                                    "steady": f["spread"]["steady"],
                                    "values": f["values"]}
    return out


def annotate(results: dict) -> dict:
    """Add ``floors_spread`` (main run and each rerun that has floors) and ``ratios`` to
    ``results`` in place; returns it."""
    if "floors" in results or "floors_end" in results:
        results["floors_spread"] = spread(results.get("floors"), results.get("floors_end"))
    for rerun in (results.get("reruns") or {}).values():
        if isinstance(rerun, dict) and ("floors" in rerun or "floors_end" in rerun):
            rerun["floors_spread"] = spread(rerun.get("floors"), rerun.get("floors_end"))
    results["ratios"] = ratios(results)
    return results


def floor_holders(results: dict) -> list:
    """``[(label, holder)]``: the main run and each rerun invocation that measured floors
    (sections rerun together share one entry, ``"rerun of A, B on DATE"``)."""
    out = []
    if "floors" in results or "floors_end" in results:
        out.append((f"run of {results.get('date', '?')}", results))
    groups = {}
    for name, rerun in (results.get("reruns") or {}).items():
        if isinstance(rerun, dict) and ("floors" in rerun or "floors_end" in rerun):
            key = (rerun.get("date"), json.dumps(rerun.get("floors"), sort_keys=True))
            groups.setdefault(key, ([], rerun))[0].append(name)
    for names, rerun in groups.values():
        out.append((f"rerun of {', '.join(names)} on {rerun.get('date', '?')}", rerun))
    return out


def warnings(results: dict) -> list:
    """The "floors moved" (or "floors not measured") warnings of the run and its reruns."""
    out = []
    for label, holder in floor_holders(results):
        w = spread(holder.get("floors"), holder.get("floors_end"))["warning"]
        if w:
            out.append(f"{label}: {w}")
    for name, used in (results.get("ratios") or ratios(results)).get("floors_used", {}).items():
        if not used["same_run"]:
            out.append(f"{name}: ratios use the floors of the {used['origin']}")
    return out


# ------------------------------------------------------------------------------ the table

def _fmt(x, spec: str, none: str = "n/a") -> str:
    x = _number(x)
    return none if x is None else format(x, spec)


def _x(x) -> str:
    """`` (1.23x)`` or nothing."""
    x = _number(x)
    return "" if x is None else f" ({x:.2f}x)"


def _pct(x, none: str = "n/a") -> str:
    x = _number(x)
    return none if x is None else f"{100 * x:.0f}%"


def _print_floors(holder: dict, title: str) -> None:
    start, end = holder.get("floors"), holder.get("floors_end")
    s = spread(start, end)
    a, b = floor_values(start), floor_values(end)
    ends = [f for f in (start, end) if _ok(f)]
    when = " -> ".join(str(f.get("measured_at", "?")) for f in ends)
    load = " -> ".join(_fmt((f.get("load_average") or [None])[0], ".1f") for f in ends)
    print(f"=== floors, {title} (measured {when or '?'}, load average {load or '?'}; "
          f"ratios use the mean of start and end)")
    for err_label, f in (("start", start), ("end", end)):
        if isinstance(f, dict) and "error" in f:
            print(f"  floors at the {err_label} failed: {f['error']}")
    print(f"  {'':30s} {'start':>10s} {'end':>10s} {'change':>8s}")
    for key, label in LABELS.items():
        if key not in a and key not in b:
            continue
        change = s["relative_change"].get(key)
        spec = "10.0f" if key.startswith("mujoco") else "10.1f"
        print(f"  {label:30s} {_fmt(a.get(key), spec, '-'):>10s} "
              f"{_fmt(b.get(key), spec, '-'):>10s} "
              f"{'' if change is None else f'{100 * change:+.1f}%':>8s}")
    if s["steady"]:
        print(f"  steady: largest change {100 * s['max_abs_change']:.1f} % "
              f"(limit {100 * s['limit']:.0f} %, {s['worst']})")
    else:
        print(f"  !!! {s['warning']}")


def _section(r: dict, name: str, title: str):
    print(f"=== {title}")
    data = r.get(name)
    if data is None:
        print("  (not measured)")
        return None
    if not _ok(data):
        print(f"  (failed: {data.get('error') if isinstance(data, dict) else data})")
        return None
    used = (r.get("ratios") or {}).get("floors_used", {}).get(name)
    if used:
        print(f"  floors: {used['origin']}")
    return data


def print_table(r: dict) -> None:
    """The figures of ``r`` (a results dict) raw and as ratios to the floors of their run."""
    if "ratios" not in r:
        r = annotate(copy.deepcopy(r))
    q = r["ratios"]
    for label, holder in floor_holders(r):
        _print_floors(holder, label)

    data = _section(r, "compute_time_per_tick_us",
                    "compute time per control tick (offline, us; x = in Python floors)")
    for law, s in (data or {}).items():
        if not _ok(s):
            continue
        x = q.get("compute_time_per_tick_us", {}).get(law, {})
        print(f"  {law:20s}: p50 {_fmt(s.get('p50'), '7.1f')}{_x(x.get('p50_in_python_floors'))}"
              f"  p99 {_fmt(s.get('p99'), '7.1f')}{_x(x.get('p99_in_python_floors'))}"
              f"  max {_fmt(s.get('max'), '8.1f')}; p50 = "
              f"{_fmt(x.get('p50_in_mujoco_pr_steps'), '.2f')} mj_steps of pr")

    data = _section(r, "offline_runner_pr_setpoint", "offline runner, pr_setpoint")
    if data:
        x = q.get("offline_runner_pr_setpoint", {})
        for label in ("with_fault_detection", "without_fault_detection"):
            o, y = data.get(label), x.get(label, {})
            if not _ok(o):
                continue
            print(f"  {label:24s}: {_fmt(o.get('realtime_factor'), '6.1f')}x real time = "
                  f"{_fmt(y.get('realtime_factor_over_mujoco_floor'), '.3f')} of the MuJoCo floor "
                  f"({_fmt(x.get('mujoco_floor_realtime_factor'), '.0f')}x); a 1 ms step costs "
                  f"{_fmt(y.get('step_wall_time_in_python_floors'), '.1f')} Python floors")

    data = _section(r, "lockstep_pr_setpoint", "lockstep through the nodes, pr_setpoint")
    for key, o in (data or {}).items():
        if not _ok(o):
            continue
        y = q.get("lockstep_pr_setpoint", {}).get(key, {})
        print(f"  {key:11s}: {_fmt(o.get('sim_seconds_per_wall_second'), '.2f')} sim s / wall s = "
              f"{_fmt(o.get('steps_per_second'), '5.0f')} steps/s = "
              f"{_pct(y.get('steps_per_second_over_ping_pong_floor'))} of the ping-pong floor "
              f"({_fmt(y.get('ping_pong_floor_steps_per_s'), '.0f')} steps/s); "
              f"criteria met: {o.get('criteria_met')}")

    data = _section(r, "realtime_1khz", "realtime 1 kHz, sim + controller + supervisor + "
                                        "recorder (latency x = over the ping-pong of its executor)")
    for key, o in (data or {}).items():
        if not _ok(o):
            if isinstance(o, dict) and "error" in o:
                print(f"  {key:16s}: failed: {o['error']}")
            continue
        y = q.get("realtime_1khz", {}).get(key, {})
        fb = y.get("floors_beside", {})
        lat = o.get("latency_us") or {}
        cpu = ", ".join(f"{k.replace('_node', '')} {100 * v:.0f}%"
                        for k, v in (o.get("cpu_fraction_per_node") or {}).items())
        on = _number(o.get("on_time_fraction"))
        print(f"  {key:16s}: {_fmt(o.get('achieved_rate_hz'), '6.1f')} states/s, on time "
              f"{'n/a' if on is None else f'{100 * on:.2f}%'}, latency p50 "
              f"{_fmt(lat.get('p50'), '.0f')} us{_x(y.get('latency_p50_over_ping_pong_p50'))}"
              f" p99 {_fmt(lat.get('p99'), '.0f')} us{_x(y.get('latency_p99_over_ping_pong_p99'))}"
              f" max {_fmt(lat.get('max'), '.0f')} us; floors: ping-pong p50/p99 "
              f"{_fmt(fb.get('ping_pong_p50_us'), '.0f')}/{_fmt(fb.get('ping_pong_p99_us'), '.0f')} us, "
              f"Python {_fmt(fb.get('python_tick_us'), '.1f')} us; CPU {cpu}; "
              f"fault reports {o.get('fault_reports', 'n/a')}")

    rob = r.get("robustness")
    if _ok(rob):
        print("=== robustness (success fraction)")
        for name, cats in rob.items():
            if isinstance(cats, dict):
                print("  " + name + ": " + ", ".join(
                    f"{c} {_fmt(v.get('success_fraction'), '.2f')}"
                    for c, v in cats.items() if isinstance(v, dict)))
    for w in warnings(r):
        print(f"!!! {w}")
