"""Subscriptions whose callback gets the message and its MessageInfo under every executor.

rclpy 7.1 (Jazzy) calls a two-parameter subscription callback as ``callback(msg, info)``
from its Python executors, but its ``rclpy.experimental.EventsExecutor`` passes the
pair as one tuple (``events_executor.cpp``: ``callback(msg_info)``); the callback then
fails with ``SystemError: null argument to internal routine`` and the node dies. The
supervisor needs the DDS receive time (``info["received_timestamp"]``) to pair states
with commands, and the benchmark runs every node under both executors.
"""

from __future__ import annotations

from typing import Any, Callable

from rclpy.node import Node
from rclpy.subscription import Subscription


def subscribe_with_info(node: Node, msg_type, topic: str,
                        callback: Callable[[Any, dict], None], qos, **kwargs) -> Subscription:
    """``node.create_subscription`` for a ``callback(msg, info)``, whatever the executor.

    ``info`` is rclpy's message info dictionary (``source_timestamp``,
    ``received_timestamp`` in ns, ``publication_sequence_number``, ...).
    """
    def deliver(msg_or_pair, info=None):
        if info is None:  # EventsExecutor: one (msg, info) tuple
            msg_or_pair, info = msg_or_pair
        callback(msg_or_pair, info)

    subscription = node.create_subscription(msg_type, topic, deliver, qos, **kwargs)
    # ``deliver`` also binds one argument, so rclpy took it for a message-only callback:
    # ask both executors for the info.
    subscription._callback_type = Subscription.CallbackType.WithMessageInfo
    return subscription
