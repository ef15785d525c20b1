"""The simulator's watchdog: a command that answers the current state is never stale.

With the controller in the simulator's process (control_loop) a stall of the loop thread
(a slow step, garbage collection, CPU starvation) stops sim time too: the held command
still answers the state the next step starts from, so braking it would be wrong (and
the supervisor would judge a braked step against that command).
"""

from uam_sim.engine import SimEngine
from uam_common.robot_spec import load_robot
from uam_sim.sim_loop import SimLoop


class SteadyClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def realtime_loop(in_process: bool):
    engine = SimEngine(load_robot("pr"))
    engine.reset([1.0, 0.0])
    clock = SteadyClock()
    loop = SimLoop(engine, 1, "realtime", command_timeout=0.05, max_command_age=0.02,
                   brake_damping=20.0, steady=clock)
    if in_process:
        loop.answer_in_process = lambda state: None
    assert loop.on_command(["q1"], [1.0], engine.time) is None
    return loop, clock


def watchdog(loop) -> bool:
    with loop.lock:
        loop._check_watchdog()
    return loop.braking


def test_in_process_a_stalled_loop_keeps_the_command_that_answers_its_state():
    loop, clock = realtime_loop(in_process=True)
    clock.now += 0.5
    assert not watchdog(loop)


def test_in_process_a_controller_that_stops_answering_is_braked():
    loop, clock = realtime_loop(in_process=True)
    with loop.lock:
        loop._advance()   # the next state, and no command for it
    clock.now += 0.5
    assert watchdog(loop)
    assert loop.stats.watchdog_trips == 1


def test_with_the_controller_apart_half_a_second_without_a_command_brakes():
    loop, clock = realtime_loop(in_process=False)
    clock.now += 0.5
    assert watchdog(loop)
