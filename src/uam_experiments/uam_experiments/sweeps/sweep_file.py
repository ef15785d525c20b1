"""Sweep files (config/sweeps/*.yaml): a base experiment, the axes, and the cases they make.

A sweep file::

    sweep:
      name: robustness                  # the file stem
      description: "..."
      experiments: [pr_setpoint, pr_fault]   # config/experiments/NAME.yaml, or paths
      categories:                       # each category: the grid of its axes
        model_mismatch:
          mass_scale: [0.9, 1.1]
          inertia_scale: [0.9, 1.1]
        position_noise:
          position_noise: {from: 1.0e-4, to: 1.0e-3, num: 2}
      figure: {x: mass_scale, y: inertia_scale}
      record_every: 100                 # states kept per case (1 in N)

``axes:`` in place of ``categories:`` is one category named ``grid``. A category's cases
are the Cartesian product of its axes' values, for every experiment. The axes are those
of :mod:`uam_experiments.sweeps.sweep_axes`; every case is checked by the experiment
validator when the file is loaded, so a bad value is refused before anything runs.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
from dataclasses import dataclass, field

import numpy as np

from uam_common.parameters import ParameterError
from uam_experiments.experiment_config import experiment_from_document, read_yaml_file
from uam_experiments.sweeps.sweep_axes import apply_axes, check_axis

__all__ = ["Case", "Sweep", "load_sweep", "sweep_from_document", "case_key"]

KEYS = ("name", "description", "experiments", "categories", "axes", "figure",
        "record_every", "stop_after_goal")


@dataclass(frozen=True)
class Case:
    """One run of a sweep (picklable: it travels to the Dask workers).

    Attributes
    ----------
    key : str
        ``experiment/category/axis=value,...``: the case's row in the table.
    experiment, category : str
    values : dict
        ``{axis: value}``.
    document : dict
        The case's experiment file, as parsed, with the axes applied.
    run : dict
        The offline runner's arguments (``delay_steps``, ``noise_seed``, ``record_every``,
        ``stop_after_goal``).
    """

    key: str
    experiment: str
    category: str
    values: dict
    document: dict
    run: dict

    @property
    def digest(self) -> str:
        """Hash of what the case runs (its experiment document and the runner's
        arguments): a row of the table whose digest differs is of another case."""
        text = json.dumps([self.document, self.run], sort_keys=True, default=str)
        return hashlib.sha1(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file."""

    name: str
    description: str
    path: str
    axes: tuple            # every axis of any category, in first-seen order
    cases: tuple           # Case, in file order
    figure: dict = field(default_factory=dict)   # {"x": axis, "y": axis} or {}


def case_key(experiment: str, category: str, values: dict) -> str:
    """The stable key of a case (values as JSON: floats by their repr)."""
    return f"{experiment}/{category}/" + ",".join(
        f"{axis}={json.dumps(value)}" for axis, value in values.items())


def _values(field_name: str, spec) -> list:
    if isinstance(spec, dict):
        unknown = set(spec) - {"from", "to", "num"}
        if unknown or not {"from", "to", "num"} <= set(spec):
            raise ParameterError(field_name, "expected a list or {from, to, num}")
        start, stop, num = spec["from"], spec["to"], spec["num"]
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                   and math.isfinite(v) for v in (start, stop)):
            raise ParameterError(field_name, "from and to must be finite numbers")
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise ParameterError(f"{field_name}.num", f"expected a whole number >= 1, "
                                                      f"got {num!r}")
        return [float(v) for v in np.linspace(start, stop, num)]
    if not isinstance(spec, list) or not spec:
        raise ParameterError(field_name, "expected a non-empty list or {from, to, num}")
    for k, value in enumerate(spec):
        if isinstance(value, float) and not math.isfinite(value):
            raise ParameterError(f"{field_name}[{k}]", f"not a finite number: {value}")
    return list(spec)


def _experiment_document(path: str, name: str, field_name: str) -> tuple[str, dict]:
    here = os.path.dirname(os.path.abspath(path))
    file = name if name.endswith(".yaml") else os.path.join(here, "..", "experiments",
                                                             f"{name}.yaml")
    file = file if os.path.isabs(file) else os.path.join(here, file)
    document = read_yaml_file(file, field_name, "experiment")
    stem = os.path.splitext(os.path.basename(file))[0]
    return stem, document


def sweep_from_document(document, path: str) -> Sweep:
    """Validate a parsed sweep file (``path``: where it is, for the experiments' paths).

    Raises
    ------
    ParameterError
        Naming the field: ``sweep.categories.delay.delay_steps[0]``, ``sweep.figure.x``,
        an experiment field a case's value breaks (``experiment.start.position``)...
    """
    if not isinstance(document, dict) or not isinstance(document.get("sweep"), dict):
        raise ParameterError("sweep", "the file has no 'sweep' section")
    s = document["sweep"]
    unknown = sorted(set(s) - set(KEYS))
    if unknown:
        raise ParameterError(f"sweep.{unknown[0]}", "unknown key; known: " + ", ".join(KEYS))
    name = s.get("name")
    if not isinstance(name, str) or not name:
        raise ParameterError("sweep.name", "required: the file stem")
    if ("categories" in s) == ("axes" in s):
        raise ParameterError("sweep.categories", "give either categories or axes")
    categories = s.get("categories") or {"grid": s.get("axes")}
    where = "sweep.categories" if "categories" in s else "sweep"
    if not isinstance(categories, dict) or not categories:
        raise ParameterError(where, "expected a mapping of categories")
    names = s.get("experiments")
    if isinstance(names, str):
        names = [names]
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise ParameterError("sweep.experiments", "expected a list of experiment names")
    run = {"record_every": s.get("record_every", 10), "stop_after_goal": s.get(
        "stop_after_goal", 0.5)}
    if isinstance(run["record_every"], bool) or not isinstance(run["record_every"], int) \
            or run["record_every"] < 1:
        raise ParameterError("sweep.record_every", "expected a whole number >= 1")
    if isinstance(run["stop_after_goal"], bool) or not isinstance(
            run["stop_after_goal"], (int, float)) or not 0 <= run["stop_after_goal"] < math.inf:
        raise ParameterError("sweep.stop_after_goal", "expected a number of s >= 0")
    bases = [_experiment_document(path, n, f"sweep.experiments[{k}]")
             for k, n in enumerate(names)]
    axes, cases = [], []
    for stem, base in bases:
        experiment = experiment_from_document(base, stem)
        joints = experiment.robot.joint_names
        for category, grid in categories.items():
            label = f"{where}.{category}" if "categories" in s else "sweep.axes"
            if not isinstance(grid, dict) or not grid:
                raise ParameterError(label, "expected a mapping of axes to values")
            for axis in grid:
                try:
                    check_axis(axis, joints)
                except ParameterError as error:
                    raise ParameterError(f"{label}.{axis}", error.reason) from error
                if axis not in axes:
                    axes.append(axis)
            lists = [_values(f"{label}.{axis}", spec) for axis, spec in grid.items()]
            for combination in itertools.product(*lists):
                values = dict(zip(grid, combination))
                key = case_key(stem, category, values)
                try:
                    doc, run_axes = apply_axes(base, values, joints)
                    experiment_from_document(doc, stem)
                except ParameterError as error:
                    raise ParameterError(error.name, f"{error.reason} (case {key})") from error
                cases.append(Case(key, stem, str(category), values, doc,
                                  {**run, **run_axes}))
    figure = s.get("figure") or {}
    if figure:
        if not isinstance(figure, dict) or set(figure) != {"x", "y"}:
            raise ParameterError("sweep.figure", "expected {x: AXIS, y: AXIS}")
        for k in ("x", "y"):
            if figure[k] not in axes:
                raise ParameterError(f"sweep.figure.{k}", f"'{figure[k]}' is not an axis of "
                                                          f"the sweep ({axes})")
    keys = [c.key for c in cases]
    if len(set(keys)) != len(keys):
        raise ParameterError(where, "two cases are the same; every case must differ")
    return Sweep(name, str(s.get("description", "")), path, tuple(axes), tuple(cases),
                 dict(figure))


def load_sweep(path: str) -> Sweep:
    """Read and validate ``config/sweeps/NAME.yaml``."""
    sweep = sweep_from_document(read_yaml_file(path, "sweep", "sweep"), path)
    stem = os.path.splitext(os.path.basename(path))[0]
    if sweep.name != stem:
        raise ParameterError("sweep.name", f"'{sweep.name}' differs from the file name "
                                           f"'{stem}'")
    return sweep
