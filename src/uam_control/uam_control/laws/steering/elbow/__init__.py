"""Iterative steering of the R_a R_u arm (passive elbow, horizontal plane; ref. [19]).

Modules, one idea each: :mod:`.parameters` (the arm's inertia constants, read off a
model), :mod:`.reduced` (dynamics under PFL), :mod:`.nilpotent` (privileged coordinates,
weights and the nilpotent approximation at the goal, with the derivation),
:mod:`.cyclic_input` (the steering input of one period and its closed-form sizing),
:mod:`.rate` (the contraction the neglected terms predict), :mod:`.contraction` (one
iteration), :mod:`.pulses` and :mod:`.transition` (reaching the contraction region),
:mod:`.settings`, :mod:`.records`, :mod:`.elbow_steering` (the phase machine). The long
derivation is ``docs/elbow_steering.md``.
"""

from uam_control.laws.steering.elbow.cyclic_input import CyclicInput, SteeringInfeasible, steer
from uam_control.laws.steering.elbow.elbow_steering import ElbowSteering
from uam_control.laws.steering.elbow.nilpotent import NilpotentApproximation
from uam_control.laws.steering.elbow.parameters import ElbowParameters
from uam_control.laws.steering.elbow.rate import predict_end_state, predicted_ratio
from uam_control.laws.steering.elbow.reduced import ReducedDynamics
from uam_control.laws.steering.elbow.settings import ElbowSteeringSettings

__all__ = ["ElbowSteering", "ElbowSteeringSettings", "ElbowParameters", "ReducedDynamics",
           "NilpotentApproximation", "CyclicInput", "steer", "SteeringInfeasible",
           "predict_end_state", "predicted_ratio"]
