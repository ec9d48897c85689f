"""The suite's topics in bags: names, types, QoS, the typestore, header stamps."""

from __future__ import annotations

import struct

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.typesys import Stores, get_typestore

from .. import convert as cv
from ..inputs import INPUTS
from ..inputs import ROLES as ROLES

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

#: The suite's topics and their types (DESIGN.md section 4), bag names without "/".
#: The inputs' from the input seam (:mod:`sensorless_speed_ros.inputs`), then the outputs.
SUITE_TOPICS: dict[str, str] = {
    **{t.topic: t.msgtype for t in INPUTS.values()},
    cv.TOPIC_SPEED: "geometry_msgs/msg/TwistWithCovarianceStamped",
    cv.TOPIC_REGRESSION: "std_msgs/msg/Float64MultiArray",
    cv.TOPIC_JOINT_ESTIMATE: "sensor_msgs/msg/JointState",
    cv.TOPIC_DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    cv.TOPIC_CLOCK: "rosgraph_msgs/msg/Clock",
}


class BagError(Exception):
    """A bag that cannot be used; the message is one line for the user."""


def qos_profile(depth: int = 1000, reliable: bool = True) -> Qos:
    """The QoS the suite's publishers offer, as rosbag2 stores it in metadata."""
    zero = QosTime(0, 0)
    return Qos(
        QosHistory.KEEP_LAST,
        depth,
        QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        QosDurability.VOLATILE,
        zero,
        zero,
        QosLiveliness.AUTOMATIC,
        zero,
        False,
    )


def bag_name(topic: str) -> str:
    """Topic as recorded: absolute name (rosbag2 stores /ns/topic)."""
    return topic if topic.startswith("/") else "/" + topic


# -- stamps of serialized messages -----------------------------------------------------
_HEADER = struct.Struct("<iI")


def header_stamp_ns(raw: bytes | memoryview) -> int:
    """Stamp of a serialized message that starts with std_msgs/Header (CDR little endian)."""
    sec, nsec = _HEADER.unpack_from(raw, 4)
    return sec * 1_000_000_000 + nsec
