"""The achieved realtime rate is judged over a window: ok, behind (WARN), overrun (ERROR)."""

import re

import pytest

from uam_common.realtime_rate import BEHIND, OK, OVERRUN, RateMonitor, StampGaps


class Wall:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def run_periods(monitor, wall, rate_hz, seconds, expected=1):
    for _ in range(int(round(rate_hz * seconds))):
        wall.t += 1.0 / rate_hz
        monitor.record(1, expected)


def test_a_loop_at_its_target_is_ok():
    wall = Wall()
    monitor = RateMonitor(1000.0, window=1.0, steady=wall)
    run_periods(monitor, wall, 1000.0, 2.0)
    report = monitor.report()
    assert report.state == OK and report.rate_hz == pytest.approx(1000.0, rel=2e-3)
    assert report.message == ""


@pytest.mark.parametrize("rate, state", [(960.0, OK), (900.0, BEHIND), (312.0, OVERRUN)])
def test_the_state_follows_the_achieved_fraction_of_the_target(rate, state):
    wall = Wall()
    monitor = RateMonitor(1000.0, window=1.0, warn_ratio=0.95, error_ratio=0.8, steady=wall)
    run_periods(monitor, wall, rate, 3.0)
    report = monitor.report()
    assert report.state == state
    assert report.rate_hz == pytest.approx(rate, rel=5e-3)
    if state == OVERRUN:
        assert re.fullmatch(r"realtime overrun: 31[23] Hz of 1000 Hz over the last 1\.0 s",
                            report.message), report.message
        assert report.values()["realtime_state"] == "overrun"


def test_nothing_is_judged_before_a_whole_window():
    wall = Wall()
    monitor = RateMonitor(1000.0, window=1.0, steady=wall)
    run_periods(monitor, wall, 100.0, 0.5)
    assert monitor.report().state == OK


def test_only_the_last_window_counts():
    wall = Wall()
    monitor = RateMonitor(1000.0, window=1.0, steady=wall)
    run_periods(monitor, wall, 300.0, 5.0)
    assert monitor.report().state == OVERRUN
    run_periods(monitor, wall, 1000.0, 1.5)
    assert monitor.report().state == OK


def test_without_a_fixed_target_the_skipped_states_are_the_target():
    # A controller that answers one state in three: 333 answers for 1000 states.
    wall = Wall()
    monitor = RateMonitor(None, window=1.0, steady=wall)
    run_periods(monitor, wall, 333.3, 2.0, expected=3)
    report = monitor.report()
    assert report.state == OVERRUN
    assert report.target_hz == pytest.approx(1000.0, rel=5e-3)


def test_an_error_ratio_above_the_warn_ratio_is_refused_by_name():
    with pytest.raises(ValueError, match="realtime_error_ratio"):
        RateMonitor(1000.0, warn_ratio=0.5, error_ratio=0.9)


def test_stamp_gaps_count_the_skipped_states_and_ignore_resets():
    gaps = StampGaps()
    assert [gaps.expected(t) for t in (0.0, 0.001, 0.002, 0.005, 0.006)] == [1, 1, 1, 3, 1]
    assert gaps.expected(0.006) == 1        # the same state again (lockstep re-publication)
    assert gaps.expected(0.0) == 1          # a reset of the sim time
    assert gaps.expected(10.0) == 1         # a jump far ahead (reset, pause)
