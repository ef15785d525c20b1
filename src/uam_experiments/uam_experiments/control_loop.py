"""control_loop: sim_node and controller_node in one process, one loop.

The process layout of ros2_control's controller manager (read -> update -> write on one
thread): the simulator's loop thread steps MuJoCo, publishes ``/joint_states`` and asks
the controller for the command of that very state, which it applies before the next
step. Nothing of the control path crosses DDS, so every period's command answers the
state it starts from (the supervisor can pair them exactly, as in lockstep:
``fault_detection.command_lag:=0``). Both nodes keep their names, parameters, topics and
services (``/effort_command`` and ``/controller/status`` are still published for the
supervisor and the recorder; the simulator does not subscribe to ``/effort_command``).
Realtime only: lockstep already pairs every state with its command.

Parameters go to each node by name, e.g.
``control_loop --ros-args -p sim_node:robot:=pr -p controller_node:robot:=pr`` or a
``--params-file`` with ``sim_node:`` and ``controller_node:`` sections.
"""

from __future__ import annotations

import sys

from uam_control.controller.controller_node import ControllerNode
from uam_common.ros.node_main import run_node
from uam_sim.sim_node import SimNode


def make_nodes() -> list:
    controller = ControllerNode(in_process=True)
    return [SimNode(in_process_controller=controller.answer_in_process), controller]


def main(args=None):
    # The loop thread must get the GIL back at once when its period is due.
    sys.setswitchinterval(2e-4)
    sys.exit(run_node(make_nodes, args))


if __name__ == "__main__":
    main()
