"""sim_node: placeholder until its issue lands; starts, logs that it is up, exits 0 on SIGINT."""

import sys

from rclpy.node import Node

from uam_sim.node_main import run_node


class SimNode(Node):
    def __init__(self):
        super().__init__('sim_node')
        self.get_logger().info('sim_node is up')


def main(args=None):
    sys.exit(run_node(SimNode, args))


if __name__ == '__main__':
    main()
