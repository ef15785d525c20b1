"""controller_node: placeholder until its issue lands; starts, logs that it is up, exits 0 on SIGINT."""

import sys

from rclpy.node import Node

from uam_sim.node_main import run_node


class ControllerNode(Node):
    def __init__(self):
        super().__init__('controller_node')
        self.get_logger().info('controller_node is up')


def main(args=None):
    sys.exit(run_node(ControllerNode, args))


if __name__ == '__main__':
    main()
