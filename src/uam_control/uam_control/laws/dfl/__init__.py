"""Dynamic feedback linearization of the (XY)_a(RR)_u robot (paper Sect. VI), no rclpy.

Modules
-------
flat_outputs
    CP4 flat output (eq. 12) and the maps (q, qdot, xi) <-> (z, ..., z^(5)) (ERRATA 7).
compensator
    The dynamic compensator (13)-(15), ERRATA 6 corrected, in jet and paper coordinates.
rest_to_rest_plan
    Degree-11 plans to rest (from rest, ERRATA 8, or from a moving state, ERRATA 7),
    regularity checks, searches over the compensator start.
tracking
    Eq. (18) gains (Hurwitz-validated).
tracking_law
    ``DFLTracking``, the ControlLaw (tracking, open loop, hold).
zoh_feedforward
    Hold-consistent open-loop effort sequences (ERRATA 9).
"""

from .flat_outputs import (FlatnessError, XYRRFlatness, centre_of_percussion_4, flat_outputs,
                           paper_xi, sixth_derivative_terms, state_from_flat_outputs,
                           xi_from_paper)
from .compensator import JetCompensator, PaperCompensator
from .rest_to_rest_plan import (DEFAULT_XI1_SEARCH, DEFAULT_XI_GOAL, DEFAULT_XI_START,
                                PlanError, RestToRestPlan, plan_from_state,
                                plan_rest_to_rest, search_rest_to_rest)
from .tracking import DEFAULT_POLE, TrackingGains, tracking_input
from .tracking_law import DFLTracking
from .zoh_feedforward import integrate_held_effort, zoh_effort_sequence

__all__ = ["FlatnessError", "XYRRFlatness", "centre_of_percussion_4", "flat_outputs",
           "paper_xi", "sixth_derivative_terms", "state_from_flat_outputs", "xi_from_paper",
           "JetCompensator", "PaperCompensator", "DEFAULT_XI1_SEARCH", "DEFAULT_XI_GOAL",
           "DEFAULT_XI_START", "PlanError", "RestToRestPlan", "plan_from_state",
           "plan_rest_to_rest",
           "search_rest_to_rest", "DEFAULT_POLE", "TrackingGains", "tracking_input",
           "DFLTracking", "integrate_held_effort", "zoh_effort_sequence"]
