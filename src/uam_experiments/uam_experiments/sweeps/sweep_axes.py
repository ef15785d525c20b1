"""What a sweep's axes change in a case: the experiment document and the runner's arguments.

An axis is named after what it perturbs; every value is checked by the experiment's own
validator once applied (:func:`uam_experiments.experiment_config.experiment_from_document`),
so a value out of range is refused naming the field, as in an experiment file.

=====================  ======================================================  ==============
axis                   what it sets                                            unit
=====================  ======================================================  ==============
``mass_scale``         ``model.mass_scale`` of the controller and the          1
                       supervisor (their models; the plant keeps its values)
``inertia_scale``      ``model.inertia_scale`` of both                          1
``model_scale``        both of the above                                        1
``friction``           the plant's viscous friction on every joint              N s/m, N m s/rad
``position_noise``     std of the measured positions' noise                    m or rad
``velocity_noise``     std of the measured velocities' noise                   m/s or rad/s
``seed``               seed of that noise                                      -
``delay_steps``        commands reach the plant this many periods late         periods
``start.<joint>``      start position of that joint                            m or rad
``goal.<joint>``       goal position of that joint                             m or rad
``<node>.<parameter>`` any parameter of ``controller_node`` or                its own
                       ``supervisor_node`` (gains, thresholds...), and those of
                       ``sim_node`` the offline runner uses (physics, noise)
``experiment.<key>``   any field of the experiment section (``duration``...)   its own
=====================  ======================================================  ==============
"""

from __future__ import annotations

import copy
import math

from uam_common.parameters import ParameterError

__all__ = ["NAMED_AXES", "NODE_SECTIONS", "RUN_AXES", "check_axis", "apply_axes"]

NODE_SECTIONS = ("sim_node", "controller_node", "supervisor_node")
#: axes that are arguments of the offline runner, not fields of the experiment file
RUN_AXES = ("delay_steps", "seed")
#: axis -> [(section, parameter)] it sets to its value
NAMED_AXES = {
    "mass_scale": [("controller_node", "model.mass_scale"),
                   ("supervisor_node", "model.mass_scale")],
    "inertia_scale": [("controller_node", "model.inertia_scale"),
                      ("supervisor_node", "model.inertia_scale")],
    "model_scale": [(node, f"model.{what}_scale") for what in ("mass", "inertia")
                    for node in ("controller_node", "supervisor_node")],
    "friction": [("sim_node", "friction")],
    "position_noise": [("sim_node", "position_noise")],
    "velocity_noise": [("sim_node", "velocity_noise")],
}


#: the simulator's parameters the offline runner uses (the others, e.g. its watchdogs,
#: belong to the node's transport and would make identical cases)
OFFLINE_SIM_PARAMETERS = ("physics_dt", "publish_rate", "friction", "effort_limits",
                          "position_noise", "velocity_noise", "noise_seed")


def _whole(value) -> bool:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value) and float(value).is_integer() and value >= 0)


def check_axis(name: str, joint_names) -> None:
    """Raise :class:`ParameterError` naming ``name`` unless it is an axis of this module
    (``joint_names``: the base experiment's robot's joints, for ``start.`` / ``goal.``)."""
    if name in NAMED_AXES or name in RUN_AXES:
        return
    head, _, rest = name.partition(".")
    if head in ("start", "goal") and rest:
        if rest not in joint_names:
            raise ParameterError(name, f"unknown joint '{rest}' (joints {list(joint_names)})")
        return
    if head == "sim_node" and rest and rest not in OFFLINE_SIM_PARAMETERS:
        raise ParameterError(name, "the offline runner does not use this parameter of the "
                                   "simulator; it uses " + ", ".join(OFFLINE_SIM_PARAMETERS))
    if head in (*NODE_SECTIONS, "experiment") and rest:
        return
    raise ParameterError(name, "unknown axis; known: " + ", ".join(
        [*NAMED_AXES, *RUN_AXES, "start.<joint>", "goal.<joint>", "<node>.<parameter>",
         "experiment.<key>"]))


def _set(document: dict, section: str, dotted: str, value) -> None:
    block = document.setdefault(section, {})
    if section != "experiment":
        block = block.setdefault("ros__parameters", {})
    *parents, leaf = dotted.split(".")
    for key in parents:
        block = block.setdefault(key, {})
    block[leaf] = value


def apply_axes(document: dict, values: dict, joint_names) -> tuple[dict, dict]:
    """The experiment document of one case and the runner's arguments.

    Parameters
    ----------
    document : dict
        The base experiment file as parsed (left unchanged).
    values : dict
        ``{axis: value}`` of the case.
    joint_names : sequence of str
        The robot's joints, in order.

    Returns
    -------
    (dict, dict)
        The case's document, and ``{"delay_steps": int, "noise_seed": int or None}``.
    """
    case = copy.deepcopy(document)
    run = {"delay_steps": 0, "noise_seed": None}
    joints = list(joint_names)
    for axis, value in values.items():
        check_axis(axis, joints)
        if axis in RUN_AXES:
            if not _whole(value):
                raise ParameterError(axis, f"expected a whole number >= 0, got {value!r}")
            run["delay_steps" if axis == "delay_steps" else "noise_seed"] = int(value)
        elif axis in NAMED_AXES:
            for section, parameter in NAMED_AXES[axis]:
                _set(case, section, parameter,
                     [value] * len(joints) if axis == "friction" else value)
        elif axis.split(".")[0] in ("start", "goal"):
            head, joint = axis.split(".", 1)
            key = "position" if head == "start" else "positions"
            block = case.setdefault("experiment", {}).setdefault(head, {})
            positions = list(block.get(key) or [])
            if len(positions) != len(joints):
                raise ParameterError(f"experiment.{head}.{key}",
                                     f"expected {len(joints)} values to vary '{joint}' in")
            positions[joints.index(joint)] = value
            block[key] = positions
        else:
            section, parameter = axis.split(".", 1)
            _set(case, section, parameter, value)
    return case, run
