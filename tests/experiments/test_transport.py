"""A message published by one process is received by another (same isolated domain)."""

import sys
import textwrap

import pytest

PUBLISHER = textwrap.dedent("""
    import rclpy, sys
    from uam_msgs.msg import ControllerStatus
    rclpy.init()
    node = rclpy.create_node('uam_test_publisher')
    pub = node.create_publisher(ControllerStatus, '/uam_test/status', 10)
    msg = ControllerStatus(law='iterative_steering', joint_names=['q1', 'q2'],
                           output_effort=[1.5, 0.0])
    def tick():
        msg.ticks += 1
        pub.publish(msg)
    node.create_timer(0.05, tick)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    rclpy.try_shutdown()
""")


@pytest.mark.ros
@pytest.mark.timeout(60)
def test_message_published_in_one_process_arrives_in_another(processes, ros_node):
    from uam_msgs.msg import ControllerStatus
    node, spin_until = ros_node
    received = []
    node.create_subscription(ControllerStatus, "/uam_test/status", received.append, 10)
    proc = processes.start([sys.executable, "-c", PUBLISHER], name="publisher")
    assert spin_until(lambda: len(received) >= 3, timeout=30), processes.output(proc)
    assert received[-1].law == "iterative_steering"
    assert list(received[-1].joint_names) == ["q1", "q2"]
    assert list(received[-1].output_effort) == [1.5, 0.0]
    assert received[-1].ticks > received[0].ticks


@pytest.mark.ros
@pytest.mark.timeout(60)
def test_processes_in_other_domains_are_not_seen(processes, ros_node, ros_domain):
    from uam_msgs.msg import ControllerStatus
    node, spin_until = ros_node
    received = []
    node.create_subscription(ControllerStatus, "/uam_test/status", received.append, 10)
    processes.start([sys.executable, "-c", PUBLISHER], name="publisher",
                    env={"ROS_DOMAIN_ID": str((ros_domain + 100) % 200 + 1)})
    spin_until(lambda: bool(received), timeout=4)
    assert received == []
