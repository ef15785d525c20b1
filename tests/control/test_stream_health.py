"""StreamHealth: when the supervisor judges /joint_states and the controller lost.

Times are steady seconds for arrivals and sim seconds for stamps, passed in (no rclpy).
The CI failure of 2026-12-23 was a supervisor stalled 0.34 s on a loaded machine: on
resuming, it counted the stall in the joint states' silence, before the queued ones came
through, and aborted the goal for a stream that never stopped. The time a node was
stalled is credited, not a restart of the count (a review found that a restart would let a
node that stalls often never see a dead stream, and bring a lost one back).
"""

from uam_control.supervisor.supervisor_diagnostics import StreamHealth


def health():
    return StreamHealth(state_timeout=0.5, controller_timeout=0.1,
                        controller_steady_timeout=5.0)


def test_a_stream_never_seen_is_not_ok_but_is_not_judged_lost():
    h = health()
    assert not h.states_ok(10.0)
    assert h.judged(10.0, 0.0) == (True, True)


def test_joint_states_silent_past_the_timeout_are_lost():
    h = health()
    h.saw_state(1.0)
    assert h.states_ok(1.5)
    assert not h.states_ok(1.51)


def test_time_the_supervisor_was_stalled_is_not_counted_in_a_silence():
    h = health()
    h.saw_state(1.0)
    h.stalled(0.34)          # the node did not run for 0.34 s after that state
    assert h.states_ok(1.6)  # it ran 0.26 s since, not 0.6 s
    assert h.states_ok(1.84)
    assert not h.states_ok(1.85)   # a stream that really stopped is still lost


def test_a_node_that_stalls_often_still_sees_a_stream_that_stopped():
    h = health()
    h.saw_state(0.0)
    now = 0.0
    for _ in range(10):      # 0.3 s stalled, then 0.2 s running, again and again
        now += 0.5
        h.stalled(0.3)
    assert not h.states_ok(now)      # 2 s of running without a state
    assert h.judged(now, 0.0)[0] is False


def test_a_stall_does_not_bring_a_lost_stream_back():
    h = health()
    h.saw_state(0.0)
    assert not h.states_ok(0.6)
    h.stalled(0.5)
    assert not h.states_ok(1.2)      # 0.7 s of running since the last state
    h.saw_state(1.3)
    assert h.states_ok(1.3)


def test_commands_silent_while_sim_time_advances_mean_the_controller_is_lost():
    h = health()
    h.saw_status(2.0)
    h.on_command(stamp=1.0, sim_time=1.0, now=2.0)
    assert h.controller_ok(2.2, sim_time=1.2)
    # 0.15 sim s without a command and 0.3 steady s of silence: lost
    assert not h.controller_ok(2.3, sim_time=1.15)


def test_after_a_stall_the_queued_states_before_their_commands_are_not_a_lost_controller():
    h = health()
    h.saw_status(2.0)
    h.on_command(stamp=1.0, sim_time=1.0, now=2.0)
    h.stalled(0.33)
    # the backlog: states 0.15 sim s ahead of the last command taken, 0.07 s of running
    assert h.controller_ok(2.4, sim_time=1.15)
    assert not h.controller_ok(2.61, sim_time=1.15)


def test_a_controller_status_silent_past_its_steady_timeout_is_lost_even_after_a_stall():
    h = health()
    h.saw_status(0.0)
    h.on_command(stamp=1.0, sim_time=1.0, now=0.0)
    h.stalled(1.0)
    assert h.controller_ok(5.9, sim_time=1.0)
    assert not h.controller_ok(6.01, sim_time=1.0)
