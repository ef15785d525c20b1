"""rosbag2 bags (MCAP storage) without rclpy: write, recover, read, convert to arrays.

Layers, each importing only those above it:

* :mod:`~uam_experiments.bags.metadata`: ``metadata.yaml`` and :class:`BagError`;
* :mod:`~uam_experiments.bags.typestore`: message definitions and CDR decoding
  (``rosbags``);
* :mod:`~uam_experiments.bags.writer`: :class:`BagWriter`, SIGKILL-safe (the
  ``mcap`` package's writer);
* :mod:`~uam_experiments.bags.recovery`: :func:`scan_mcap`, an MCAP file
  without footer (the ``mcap`` package's stream reader);
* :mod:`~uam_experiments.bags.reader`: :func:`read_messages`, :func:`read_bag`,
  :func:`bag_summary` (``rosbags`` for complete bags, the scan otherwise);
* :mod:`~uam_experiments.bags.arrays`: :func:`joint_state_arrays`.
"""

from uam_experiments.bags.arrays import JointStateArrays, joint_state_arrays, stamp_seconds
from uam_experiments.bags.metadata import BagError
from uam_experiments.bags.reader import (BagMessage, BagSummary, bag_summary, message_counts,
                                         read_bag, read_messages)
from uam_experiments.bags.recovery import McapScan, scan_mcap
from uam_experiments.bags.typestore import make_typestore
from uam_experiments.bags.writer import BagWriter, offered_qos

__all__ = [
    "BagError", "BagMessage", "BagSummary", "BagWriter", "JointStateArrays", "McapScan",
    "bag_summary", "joint_state_arrays", "make_typestore", "message_counts", "offered_qos",
    "read_bag", "read_messages", "scan_mcap", "stamp_seconds",
]
