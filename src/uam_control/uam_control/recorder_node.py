"""recorder_node: placeholder until its issue lands; starts, logs that it is up, exits 0 on SIGINT."""

import sys

from rclpy.node import Node

from uam_sim.node_main import run_node


class RecorderNode(Node):
    def __init__(self):
        super().__init__('recorder_node')
        self.get_logger().info('recorder_node is up')


def main(args=None):
    sys.exit(run_node(RecorderNode, args))


if __name__ == '__main__':
    main()
