"""A user may lower the loop's rate (``publish_rate``, ``control_rate``) on a slower machine:
at 250 Hz the laws still reach the paper's goals (offline, deterministic)."""

import pytest

from uam_experiments.offline_runner import run_offline

from test_offline_runner import experiment, final_errors

pytestmark = pytest.mark.timeout(300)

AT_250_HZ = {"sim_node": {"publish_rate": 250.0},
             "controller_node": {"control_rate": 250.0}}


@pytest.mark.parametrize("name", ["pr_setpoint", "xyrr_dfl"])
def test_at_250_hz_the_papers_examples_still_reach_their_goals(name):
    exp = experiment(name)
    result = run_offline(exp, overrides=AT_250_HZ)
    assert result.goal_success, result.goal_message
    e, v = final_errors(exp, result)
    assert e < 1e-3 and v < 1e-3, (e, v)     # the acceptance of the 1 kHz runs
    # one state every 4 ms of sim time
    assert result.t[1] - result.t[0] == pytest.approx(0.004)
