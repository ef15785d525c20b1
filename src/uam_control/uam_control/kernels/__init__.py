"""Numba-compiled per-sample kernels of the estimators, the fault detector and the control
laws (no rclpy).

Importing the package imports every kernel module of this folder, so that
:func:`compile_all` (call it once at start-up, before the control loop) compiles all of
them whatever the caller imported before. A new kernel module registers its kernels with
the decorator :func:`uam_control.kernels.jit.kernel` and is added to the import below
(``tests/test_compiled_kernels.py`` fails for a module that registers kernels and is
missing here).
"""

# Imported for their registration with compile_all (a module's kernels register
# themselves when it is imported).
from uam_control.kernels import (bound_kernels, calibration_kernels,  # noqa: F401
                                 computed_torque_kernels, detector_kernels, dfl_kernels, filter_kernels,
                                 model_kernels, monitor_kernels, observer_kernels,
                                 pfl_kernels, steering_kernels)
from uam_control.kernels.jit import AVAILABLE, compile_all, registered

__all__ = ["AVAILABLE", "compile_all", "registered", "kernels_ready_note"]


def kernels_ready_note(seconds: float) -> str:
    """What a node logs at start-up once :func:`compile_all` took ``seconds`` (s)."""
    if not AVAILABLE:
        return "numba is not installed: the laws and the observer run their Python references"
    return (f"{len(registered())} numba kernels ready in {seconds:.2f} s (compiled, or loaded "
            f"from numba's cache), before the loop")
