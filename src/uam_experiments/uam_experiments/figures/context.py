"""What every figure of an experiment needs, computed once from its run and summary."""

from __future__ import annotations

import math

import numpy as np

from uam_experiments.analysis import phase_intervals


def experiment_value(experiment, key, default=None):
    """``experiment[key]``, or ``default`` when there is no such value (or no experiment)."""
    try:
        return experiment[key]
    except (KeyError, TypeError, AttributeError):
        return default


class FigureContext:
    """An experiment's run prepared for the figures.

    Attributes
    ----------
    experiment : Experiment or mapping
    run : RunData
    summary : dict
        ``summary.json`` as computed so far (may be empty).
    robot : RobotSpec
    name, paper : str
        The experiment's name and the paper figures it reproduces (for titles).
    goal : ndarray, shape (n,) or (0,)
        Goal joint positions, robot order.
    has_status : bool
        Whether ``/controller/status`` was recorded.
    phases : list of dict
        Controller phases as intervals: ``phase``, ``label``, ``start``, ``end`` (s).
    iteration_starts : list of (float, int)
        Times (s) at which a contraction iteration starts, and its number.
    events : list of (float, str, str)
        Fault events sorted by time (s): kind (a key of ``EVENT_STYLE``), label.
    fault_experiment : bool
        A fault was injected or reported.
    """

    def __init__(self, experiment, run, summary):
        self.experiment = experiment
        self.run = run
        self.summary = summary
        self.robot = run.robot
        self.name = experiment_value(experiment, "name", "") or summary.get("experiment", "")
        self.paper = experiment_value(experiment, "paper_figures", "") or \
            summary.get("paper_figures", "")
        self.goal = np.asarray(experiment_value(experiment, "goal.positions", []) or [],
                               dtype=float)
        st = run.status
        self.has_status = st is not None and len(st) > 0
        self.phases = self._phases() if self.has_status else []
        self.iteration_starts = self._iteration_starts() if self.has_status else []
        self.events = self._fault_events()
        self.fault_experiment = bool(run.faults) or \
            bool(experiment_value(experiment, "faults.joints", []))

    def _phases(self):
        st = self.run.status
        laws = list(st["law"])
        keys = list(zip(laws, st["phase"]))
        several_laws = len({law for law in laws if law not in ("", "idle")}) > 1
        out = []
        for iv in phase_intervals(np.asarray(st.t, dtype=float), keys):
            law, phase = iv["phase"]
            phase = phase or law or "?"
            out.append({"phase": phase, "start": iv["start"], "end": iv["end"],
                        "label": f"{phase} ({law})" if several_laws and law else phase})
        return out

    def _iteration_starts(self):
        st = self.run.status
        it = np.asarray(st["iteration"], dtype=float)
        if it.size < 2:
            return []
        k = np.flatnonzero(np.diff(it) > 0) + 1
        return [(float(st.t[j]), int(it[j])) for j in k]

    def _fault_events(self):
        """Injected onsets, detections, isolations and (around a fault) law switches."""
        events = []
        onsets = {}
        for f in self.summary.get("injected_faults") or []:
            t = f.get("onset_time", f.get("at_time"))
            if t is not None and math.isfinite(float(t)):
                onsets.setdefault(round(float(t), 6), []).append(f.get("joint", "?"))
        if not onsets:  # no summary: the onsets the experiment asked for
            for j, t in zip(experiment_value(self.experiment, "faults.joints", []) or [],
                            experiment_value(self.experiment, "faults.at_times", []) or []):
                onsets.setdefault(round(float(t), 6), []).append(j)
        for t, joints in onsets.items():
            events.append((t, "onset", f"injected onset {'+'.join(joints)}"))
        for kind, key, word in (("detection", "detection_time", "detected"),
                                ("isolation", "isolation_time", "isolated")):
            times = {}
            for f in self.run.faults or []:
                t = f.get(key)
                if t is not None and math.isfinite(float(t)):
                    times.setdefault(round(float(t), 6), []).append(
                        f"{f.get('joint', '?')}" + (f" ({f['kind']})" if kind == "detection"
                                                    and f.get("kind") else ""))
            for t, joints in times.items():
                events.append((t, kind, f"{word} {'+'.join(joints)}"))
        if self.has_status and (onsets or self.run.faults):
            laws = list(self.run.status["law"])
            t = self.run.status.t
            for k in range(1, len(laws)):
                if laws[k] != laws[k - 1] and laws[k - 1] not in ("", "idle"):
                    events.append((float(t[k]), "switch", f"law \u2192 {laws[k]}"))
        events.sort()
        return events

    def fault_windows(self, max_windows=2):
        """Zoom windows ``[(t0, t1)]`` (s) around the first clusters of fault events.

        Events less than 0.5 s apart form one cluster; a window pads its cluster by half
        its span (at least 0.1 s) and stays within the run.
        """
        if not self.events:
            return []
        clusters = []
        for t, _, _ in self.events:
            if clusters and t - clusters[-1][1] <= 0.5:
                clusters[-1][1] = t
            else:
                clusters.append([t, t])
        t_lo, t_hi = float(self.run.states.t[0]), float(self.run.states.t[-1])
        out = []
        for a, b in clusters[:max_windows]:
            pad = max(0.1, 0.5 * (b - a))
            out.append((max(a - pad, t_lo), min(b + pad, t_hi)))
        return out

    def title(self, what, paper, *details):
        """``what — experiment`` / detail lines / ``(cf. paper ...)``."""
        name = f" \u2014 {self.name}" if self.name else ""
        lines = [f"{what}{name}", *[d for d in details if d], f"(cf. paper {paper})"]
        return "\n".join(lines)
