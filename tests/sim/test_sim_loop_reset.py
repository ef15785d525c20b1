"""The simulator's reset (no ROS): counted, announced before the new start's first state,
and a lockstep supervisor's progress from before a time reset does not count."""

from uam_sim.engine import SimEngine
from uam_common.robot_spec import load_robot
from uam_sim.sim_loop import SimLoop


def lockstep_loop():
    engine = SimEngine(load_robot("pr"))
    engine.reset([1.0, 0.0])
    return SimLoop(engine, 1, "lockstep", command_timeout=0.05, max_command_age=0.02,
                   brake_damping=20.0, supervisor_lag=0.01)


def test_every_reset_is_counted_and_announced_with_its_time_before_the_lock_is_released():
    loop = lockstep_loop()
    for _ in range(5):
        assert loop.on_command(["q1"], [1.0], loop.engine.time) is None
    announced = []

    def announce(count, time):
        # The loop thread cannot publish a state of the new start meanwhile.
        assert not loop.lock.acquire(blocking=False)
        announced.append((count, time, loop.engine.q.tolist()))

    assert loop.reset([0.5, 0.2], [0.0, 0.0], reset_time=False, clear_faults=False,
                      announce=announce) == 1
    assert loop.reset([0.3, 0.1], [0.0, 0.0], reset_time=True, clear_faults=False,
                      announce=announce) == 2
    assert announced == [(1, 0.005, [0.5, 0.2]), (2, 0.0, [0.3, 0.1])]
    assert loop.stats.resets == 2


def test_a_failed_reset_is_neither_counted_nor_announced():
    loop = lockstep_loop()
    announced = []
    try:
        loop.reset([99.0, 0.0], [0.0, 0.0], reset_time=False, clear_faults=False,
                   announce=lambda *a: announced.append(a))
    except ValueError as error:
        assert "q" in str(error)
    else:
        raise AssertionError("a slide outside its range was accepted")
    assert announced == [] and loop.stats.resets == 0


def test_after_a_time_reset_the_old_runs_supervisor_progress_does_not_hold_the_sim_back():
    loop = lockstep_loop()
    for _ in range(50):
        loop.on_supervisor_progress(loop.engine.time)
        assert loop.on_command(["q1"], [1.0], loop.engine.time) is None
    loop.reset([0.5, 0.2], [0.0, 0.0], reset_time=True, clear_faults=False)
    loop.on_supervisor_progress(0.049)   # in flight from before the reset: ignored
    steps = loop.stats.steps
    for _ in range(5):   # within supervisor_lag of nothing reported: steps at once
        assert loop.on_command(["q1"], [1.0], loop.engine.time) is None
    assert loop.stats.steps == steps + 5
    loop.on_supervisor_progress(loop.engine.time)
    for _ in range(20):  # then it waits for the supervisor, as before the reset
        loop.on_command(["q1"], [1.0], loop.engine.time)
    assert loop.stats.supervisor_waits >= 1


def test_lockstep_states_leave_in_the_order_of_their_times_whatever_thread_publishes():
    # The loop thread re-publishes the current state while it waits; the command thread
    # steps and publishes the next one. A publication that takes time (a loaded machine)
    # must not let a re-published state leave after a newer one: the supervisor would
    # take the sim time going back for a reset.
    import threading
    import time as clock
    engine = SimEngine(load_robot("pr"))
    engine.reset([1.0, 0.0])
    loop = SimLoop(engine, 1, "lockstep", command_timeout=5.0, max_command_age=0.02,
                   brake_damping=20.0, resend_period=1e-4)
    published = []
    guard = threading.Lock()

    def publish(state):
        clock.sleep(2e-4)                 # a slow publication widens any window
        with guard:
            published.append(state.time)

    runner = threading.Thread(target=loop.run, args=(publish,), daemon=True)
    runner.start()
    try:
        for _ in range(300):
            loop.on_command(["q1"], [0.0], loop.engine.time, publish=publish)
    finally:
        loop.stop()
        runner.join(timeout=10)
    assert not runner.is_alive()
    assert len(published) > 300
    backwards = [(a, b) for a, b in zip(published, published[1:]) if b < a - 1e-12]
    assert backwards == []


def test_the_step_hook_runs_with_the_lock_held_in_both_modes_so_a_viewer_needs_no_lock():
    # sim_node syncs its viewer from on_step. It once took the lock itself from the publish
    # callback, which lockstep calls with the lock held: the first command deadlocked.
    for mode in ("lockstep", "realtime"):
        engine = SimEngine(load_robot("pr"))
        engine.reset([1.0, 0.0])
        loop = SimLoop(engine, 1, mode, command_timeout=5.0, max_command_age=0.02,
                       brake_damping=20.0)
        held = []
        loop.on_step = lambda: held.append(loop.lock.locked())
        published = []
        for _ in range(3):
            assert loop.on_command(["q1"], [0.5], loop.engine.time,
                                   publish=lambda s: published.append(loop.lock.locked())) \
                is None
            if mode == "realtime":
                with loop.lock:
                    loop._advance()
        assert held == [True] * 3, (mode, held)
        if mode == "lockstep":
            assert published == [True] * 3   # (the contract a publish callback must keep)
