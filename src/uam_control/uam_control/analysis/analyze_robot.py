"""analyze_robot: print the Table I properties of robot files (no rclpy).

Usage::

    analyze_robot ROBOT [ROBOT ...] [--passive JOINT ...] [--json]

ROBOT is a robot name (``config/robots/NAME.yaml``, installed) or a path to a robot file;
``--passive`` removes the actuators of the named joints first (a fault; a joint a robot
does not have is an error); ``--json`` prints one JSON document (a list, one object per
robot) instead of the text report. Exit status 0, or 2 for a bad robot file or joint (the
message names the field).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from uam_common.parameters import ParameterError
from uam_common.robot_spec import load_robot
from uam_control.analysis.structural_properties import COLUMNS, StructuralProperties, analyze

EXIT_OK = 0
EXIT_BAD_ROBOT = 2


def as_json(props: StructuralProperties) -> dict:
    """Plain types of ``props``, with the derived verdicts and the printed Table I entry.

    Parameters
    ----------
    props : StructuralProperties

    Returns
    -------
    dict
        ``dataclasses.asdict(props)`` plus ``linearly_controllable`` (overall and per
        equilibrium) and ``table_one`` (column -> text, or None).
    """
    data = dataclasses.asdict(props)
    data.update(designed_laws=dict(props.designed_laws), tolerances=dict(props.tolerances),
                linearly_controllable=props.linearly_controllable)
    for entry, equilibrium in zip(data["equilibria"], props.equilibria):
        entry["linearly_controllable"] = equilibrium.linearly_controllable
    claims = props.table_one()
    data["table_one"] = None if claims is None else dict(zip(COLUMNS, claims))
    return data


def main(argv=None) -> int:
    """Run the executable.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0, or 2 when a robot file or a ``--passive`` joint is rejected.
    """
    parser = argparse.ArgumentParser(prog="analyze_robot", description=__doc__.split("\n")[0])
    parser.add_argument("robots", nargs="+", metavar="ROBOT",
                        help="robot name (config/robots/NAME.yaml) or robot file path")
    parser.add_argument("--passive", nargs="+", default=[], metavar="JOINT",
                        help="joints whose actuators are removed first (a fault)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of text")
    options = parser.parse_args(argv)
    results = []
    for robot in options.robots:
        try:
            spec = load_robot(robot)
            if options.passive:
                spec = spec.with_passive(options.passive)
        except ParameterError as error:
            print(f"analyze_robot: {robot}: {error}", file=sys.stderr)
            return EXIT_BAD_ROBOT
        except KeyError as error:
            print(f"analyze_robot: {robot}: --passive: {error.args[0]}", file=sys.stderr)
            return EXIT_BAD_ROBOT
        results.append(analyze(spec))
    if options.json:
        print(json.dumps([as_json(p) for p in results], indent=2))
    else:
        print("\n\n".join(p.report() for p in results))
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
