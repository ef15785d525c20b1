"""Dynamic feedback linearization of the (XY)_a(RR)_u robot (paper Sect. VI), no rclpy.

Modules, each importing only those above it
-------------------------------------------
modes, settings
    ``Mode``, ``Phase``, ``OpenLoopInput`` (the published strings); ``DflSettings``
    (``dfl.*`` parameters) and the defaults derived from it.
flat_outputs
    CP4 flat output (eq. 12) and the maps (q, qdot, xi) <-> (z, ..., z^(5)) (ERRATA 7).
compensator
    The dynamic compensator (13)-(15), ERRATA 6 corrected, in jet and paper coordinates.
plan_error
    ``PlanError`` and the argument checks raising it.
plan_checks
    Regularity (17) and limit checks of a plan, ``PlanReport``.
plan
    ``RestToRestPlan``: the degree-11 flat-output polynomials and their evaluation.
plan_construction
    Plans to rest from rest (ERRATA 8) or from a moving state (ERRATA 7).
plan_search
    Searches over the compensator end values and T; ``plan_from_state``.
tracking
    Eq. (18) gains (Hurwitz-validated).
flat_tracking
    ``FlatTracking``, the ControlLaw tracking a plan (tracking, hold).
zoh_feedforward
    Hold-consistent open-loop effort sequences (ERRATA 9).
tracking_law
    ``DFLTracking``: ``FlatTracking`` plus the open loop and ``from_spec``.
"""

from .modes import Mode, OpenLoopInput, Phase
from .settings import (DEFAULT_OPEN_LOOP_INPUT, DEFAULT_POLE, DEFAULT_XI_GOAL,
                       DEFAULT_XI_START, DflSettings)
from .flat_outputs import (FlatnessError, XYRRFlatness, centre_of_percussion_4, flat_outputs,
                           paper_xi, sixth_derivative_terms, state_from_flat_outputs,
                           xi_from_paper)
from .compensator import JetCompensator, PaperCompensator
from .plan_error import PlanError
from .plan_checks import C34_MIN, XI1_MIN, PlanReport, SearchCandidate, XiChoice
from .plan import RestToRestPlan
from .plan_construction import construct_plan, plan_rest_to_rest
from .plan_search import DEFAULT_XI1_SEARCH, plan_from_state, search_rest_to_rest
from .tracking import TrackingGains, tracking_input
from .flat_tracking import FlatTracking
from .zoh_feedforward import integrate_held_effort, zoh_effort_sequence
from .tracking_law import DFLTracking

__all__ = ["Mode", "OpenLoopInput", "Phase", "DEFAULT_OPEN_LOOP_INPUT", "DEFAULT_POLE",
           "DEFAULT_XI_GOAL", "DEFAULT_XI_START", "DflSettings", "FlatnessError",
           "XYRRFlatness", "centre_of_percussion_4", "flat_outputs", "paper_xi",
           "sixth_derivative_terms", "state_from_flat_outputs", "xi_from_paper",
           "JetCompensator", "PaperCompensator", "PlanError", "C34_MIN", "XI1_MIN",
           "PlanReport", "SearchCandidate", "XiChoice", "RestToRestPlan", "construct_plan",
           "plan_rest_to_rest", "DEFAULT_XI1_SEARCH", "plan_from_state",
           "search_rest_to_rest", "TrackingGains", "tracking_input", "FlatTracking",
           "integrate_held_effort", "zoh_effort_sequence", "DFLTracking"]
