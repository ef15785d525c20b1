"""Settings of the gravity arms' swing-up and balance (issue 16), declared once as parameters."""

from __future__ import annotations

from dataclasses import dataclass

from uam_common.settings import setting

__all__ = ["SwingUpSettings", "SWINGUP_METHODS"]

#: How the arm is swung up: an optimized trajectory tracked by time-varying LQR, or energy
#: pumping through collocated PFL.
SWINGUP_METHODS = ("trajectory", "energy")


@dataclass(frozen=True)
class SwingUpSettings:
    """``swingup.*``."""

    method: str = setting("str", "trajectory", "",
                          "swing-up: trajectory = an optimized swing-up tracked by "
                          "time-varying LQR (from where the arm is); energy = energy "
                          "pumping through collocated PFL (also the recovery when the arm "
                          "falls out of the catch region)", choices=SWINGUP_METHODS)
    lqr_q: tuple = setting("float_list", [10.0, 10.0, 1.0, 1.0], "rad^-2, (rad/s)^-2",
                           "balance LQR state weights (q1, q2, q1', q2')", length=4,
                           min=0.0, exclusive_min=True)
    lqr_r: float = setting("float", 1.0, "(N m)^-2", "balance LQR torque weight",
                           min=0.0, exclusive_min=True)
    catch_estimate: str = setting("str", "simulation", "",
                                  "the LQR's region of attraction: lyapunov = the sampled "
                                  "sublevel set of V = dx^T P dx on which V decreases "
                                  "(conservative); simulation = the larger one the clipped "
                                  "LQR is seen to bring back on the nonlinear model",
                                  choices=("simulation", "lyapunov"))
    catch_fraction: float = setting("float", 1.0, "",
                                    "catch when V = dx^T P dx is below this fraction of "
                                    "the estimated region of attraction's level rho*",
                                    min=0.0, exclusive_min=True, max=1.0)
    # (the simulated region's caught trajectories rise up to ~6.4 rho* on the way back)
    release_factor: float = setting("float", 10.0, "",
                                    "while balancing, swing up again (energy) once V "
                                    "exceeds this multiple of rho*", min=1.0)
    balance_tolerance: float = setting("float", 0.01, "rad, rad/s",
                                       "phase balance (the law done) once every error "
                                       "from the upright is within this", min=0.0,
                                       exclusive_min=True)
