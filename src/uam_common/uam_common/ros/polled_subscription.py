"""Subscriptions that the executor does not take from: a node takes them in batches.

At 1 kHz an rclpy executor wakes, takes and dispatches every message on its own; a node
that only needs its messages every few milliseconds (the recorder, the supervisor in
realtime) saves most of that by taking everything that arrived, in DDS reception order,
from a timer or a thread of its own.
"""

from __future__ import annotations

from operator import itemgetter
from typing import Any, Callable, Sequence

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription

_BY_RECEPTION = itemgetter(0)


def polled_subscription(node: Node, msg_type, topic: str, qos: QoSProfile) -> Subscription:
    """A subscription the executor does not take from (the intake thread does).

    What ``Node.create_subscription`` does (rclpy 7.1) without registering the
    subscription with the node, and without QoS event handlers: with
    rmw_fastrtps an event handler in the wait set wakes the executor for every
    message, which is the cost this avoids (the recorder checks QoS
    compatibility and sequence gaps itself). Destroy with ``.destroy()``.
    """
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.type_support import check_is_valid_msg_type

    check_is_valid_msg_type(msg_type)
    with node.handle:
        impl = _rclpy.Subscription(node.handle, msg_type, topic, qos.get_c_qos_profile())
    return Subscription(impl, msg_type, topic, lambda *_: None, node.default_callback_group,
                        qos, True,
                        event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))


def take_in_reception_order(
        polled: Sequence[tuple[Subscription, Callable[[Any, dict], None]]]) -> int:
    """Take every waiting message of every subscription and hand each, oldest DDS
    reception first, to its callback as ``callback(msg, info)``; returns how many.

    Messages of one topic keep their order (the sort is stable).
    """
    batch = []
    for subscription, callback in polled:
        handle = subscription.handle
        with handle:
            while True:
                taken = handle.take_message(subscription.msg_type, False)
                if taken is None:
                    break
                msg, info = taken
                batch.append((info["received_timestamp"], callback, msg, info))
    batch.sort(key=_BY_RECEPTION)
    for _, callback, msg, info in batch:
        callback(msg, info)
    return len(batch)
