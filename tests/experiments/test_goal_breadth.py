"""bench/goal_breadth.py on a subset: seeded start/goal pairs of both robots, offline in a
process pool, each reached or refused with its reason, none failed (the bench runs 200 per
robot; docs/benchmarks.md has the figures). Nothing about speed is asserted."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
import goal_breadth as gb  # noqa: E402

pytestmark = pytest.mark.timeout(900)


def test_pairs_are_seeded_and_drawn_within_each_robots_box():
    for robot, (_, box) in gb.BASES.items():
        pairs = gb.draw_pairs(robot, 50, seed=3)
        assert pairs == gb.draw_pairs(robot, 50, seed=3)
        assert pairs != gb.draw_pairs(robot, 50, seed=4)
        for p in pairs:
            for key in ("start", "goal"):
                assert all(lo <= v <= hi for v, (lo, hi) in zip(p[key], box))


def test_singular_pairs_start_with_link_4_orthogonal_to_link_3_on_both_sides():
    pairs = gb.draw_pairs("xyrr", 20, seed=14, singular=True)
    assert all(abs(abs(p["start"][3]) - math.pi / 2) < 1e-12 for p in pairs)
    assert {math.copysign(1, p["start"][3]) for p in pairs} == {-1.0, 1.0}
    assert all(abs(p["goal"][3]) <= 1.5 for p in pairs)


def test_the_summary_counts_outcomes_and_reasons_without_their_numbers():
    rows = [{"index": 0, "start": [0, 0], "goal": [0, 1], "outcome": "reached",
             "message": "", "time_to_goal_s": 20.0, "peak_effort": 10.0,
             "goal_check_s": 1e-3, "first_law_build_s": 1e-3},
            {"index": 1, "start": [0, 0], "goal": [0, 0], "outcome": "refused",
             "message": "goal: q2d = 0.01 is within 0.02 rad", "time_to_goal_s": None,
             "peak_effort": 0.0, "goal_check_s": 1e-3, "first_law_build_s": None},
            {"index": 2, "start": [0, 0], "goal": [0, 0], "outcome": "refused",
             "message": "goal: q2d = 3.15 is within 0.02 rad", "time_to_goal_s": None,
             "peak_effort": 0.0, "goal_check_s": 1e-3, "first_law_build_s": None}]
    s = gb.summarize(rows)
    assert (s["reached"], s["refused"], s["failed"]) == (1, 2, 0)
    assert list(s["refused_reasons"].values()) == [2]
    assert s["time_to_goal_s"]["n"] == 1 and s["failed_pairs"] == []


@pytest.mark.slow
def test_a_subset_of_pairs_of_both_robots_is_reached_or_refused_never_failed():
    # pr: a goal on the quadrant boundary q2d = pi/2 + 0.017 (the approach) and a plain
    # one; xyrr: two motions of several metres (regulate: the planner picks the time).
    pr = [p for p in gb.draw_pairs("pr", 11, seed=14) if p["index"] in (7, 10)]
    assert abs(pr[0]["goal"][1] - math.pi / 2) < 0.02
    rows = gb.run_all("pr", pr, 200.0, jobs=2, progress=lambda *_: None)
    rows += gb.run_all("xyrr", gb.draw_pairs("xyrr", 2, seed=14), 200.0, jobs=2,
                       progress=lambda *_: None)
    for row in rows:
        assert row["outcome"] in ("reached", "refused"), row
        assert row["outcome"] == "reached" or row["message"], row
    assert sum(r["outcome"] == "reached" for r in rows) == 4, rows
