"""A subscription made with subscribe_with_info gets (msg, info) under every rclpy executor.

rclpy 7.1's EventsExecutor hands a plain two-parameter callback one (msg, info) tuple and
the node dies; the supervisor and the recorder need the info (DDS receive times).
"""

import time

import pytest


def _receive_under(executor_name: str, ros_domain: int, use_helper: bool):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    from std_msgs.msg import String

    from uam_common.ros.message_info import subscribe_with_info

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    node = rclpy.create_node("uam_test_message_info", context=context)
    got = []
    try:
        def callback(msg, info):
            got.append((msg, info))
        if use_helper:
            subscribe_with_info(node, String, "/uam_test/info", callback, 10)
        else:
            node.create_subscription(String, "/uam_test/info", callback, 10)
        pub = node.create_publisher(String, "/uam_test/info", 10)
        executor = (EventsExecutor(context=context) if executor_name == "events"
                    else SingleThreadedExecutor(context=context))
        executor.add_node(node)
        deadline = time.monotonic() + 10
        try:
            while time.monotonic() < deadline and len(got) < 3:
                pub.publish(String(data="hello"))
                executor.spin_once(timeout_sec=0.05)
        finally:
            executor.remove_node(node)  # before destroying it (the EventsExecutor aborts)
            executor.shutdown()
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
    return got


@pytest.mark.ros
@pytest.mark.timeout(60)
@pytest.mark.parametrize("executor_name", ["single", "events"])
def test_callback_gets_message_and_receive_time_under_every_executor(executor_name,
                                                                     ros_domain):
    before = time.time_ns()
    got = _receive_under(executor_name, ros_domain, use_helper=True)
    assert len(got) >= 3
    msg, info = got[0]
    assert msg.data == "hello"
    assert before <= info["received_timestamp"] <= time.time_ns()


@pytest.mark.ros
@pytest.mark.timeout(60)
def test_events_executor_breaks_a_plain_two_parameter_callback(ros_domain):
    """The rclpy behaviour the helper works around: if this stops failing, the helper can go."""
    with pytest.raises(SystemError, match="null argument to internal routine"):
        _receive_under("events", ros_domain, use_helper=False)
