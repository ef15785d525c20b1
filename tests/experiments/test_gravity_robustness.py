"""bench/gravity_robustness.py: the categories span the leaderboard's ranges, the success
test is the leaderboard's, and one real offline case runs (nothing about speed is asserted)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
import gravity_robustness as gr  # noqa: E402

pytestmark = pytest.mark.timeout(600)


def test_the_categories_span_the_leaderboards_ranges():
    scales = [c["controller_node"]["model.mass_scale"] for c in gr.CATEGORIES["model_mismatch"]]
    noise = [c["sim_node"]["velocity_noise"] for c in gr.CATEGORIES["velocity_noise"]]
    delays = [c["_delay_s"] for c in gr.CATEGORIES["delay"]]
    assert (scales[0], scales[-1], len(scales)) == (0.75, 1.25, gr.VALUES)
    assert (noise[0], noise[-1]) == (0.0, 0.5) and (delays[0], delays[-1]) == (0.0, 0.04)
    assert all(abs(d / 0.002 - round(d / 0.002)) < 1e-9 for d in delays)   # whole steps


def test_the_final_error_is_wrapped_about_the_upright():
    np.testing.assert_allclose(gr.final_error([-math.pi, 2 * math.pi + 0.1], [0.5, -1.0]),
                               [0.0, 0.1, 0.5, 1.0], atol=1e-12)


def test_a_nominal_case_succeeds_with_the_leaderboards_test():
    row = gr.run_case("acrobot", "delay", {"_delay_s": 0.0})
    assert row["success"] and row["goal_reached"]
    assert max(row["final_error"]) < 1e-6
