"""The input seam: every way a drive hands the estimator its measurements, declared once.

A transport is a role (``current``, ``voltage``, ``samples``, ``truth``), its default
topic, its message type and the two decoders of its messages: ``live`` for the message
objects a subscription delivers (speed_estimator), ``bag`` for the serialized messages
of a recording (the bag reader, vectorised over many at once). Both give the same
values: the same stamps as integer nanoseconds, the same Clarke transform of phase
(``*abc``) values, the same layout checks of a batch. The node's subscriptions, the bag
reader's topic matching, ``--topic ROLE=TOPIC`` of the offline tools, bag_player's
default topics and the diagnostics' "waiting for input" line read :data:`INPUTS`.

The layouts (DESIGN.md section 4):

- ``current`` and ``voltage``: per-sample halves (geometry_msgs/Vector3Stamped, x, y
  alpha and beta, or x, y, z the phases a, b, c when the frame_id ends in ``abc``),
  paired by exact stamp; a current without any voltage on the bus runs the methods
  that need only the current;
- ``samples``: batches (std_msgs/Float64MultiArray, rows t, i_alpha, i_beta, v_alpha,
  v_beta), any number of samples a message;
- ``truth``: the rotor's speed and angle (sensor_msgs/JointState, the joint ``rotor``
  or the only one).

Another stack's topics: remap them onto these (``--ros-args -r``) live, or name them by
role offline (``--topic current=/drive/i_abc``); :func:`parse_roles` checks the roles.
Adding a transport: one :class:`Transport` here with its two decoders, and its handler
in speed_estimator.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from . import convert as cv


@dataclass(frozen=True, kw_only=True)
class Transport:
    """One input of the estimator.

    Attributes
    ----------
    role : str
        What it carries, the name ``--topic ROLE=TOPIC`` uses.
    topic : str
        Its default (relative) topic.
    msgtype : str
        The ROS message type, as rosbag2 names it.
    live : callable
        A message object -> its values (:mod:`.convert`).
    bag : str
        The function of :mod:`.bag.cdr` that decodes a list of its serialized messages
        into arrays (named: the bag reader resolves it, so this table imports nothing
        of the bag package, which reads it).
    measurement : bool
        A measurement (current, voltage, samples), not the truth.
    """

    role: str
    topic: str
    msgtype: str
    live: Callable[..., Any]
    bag: str
    measurement: bool = True

    def message_class(self) -> type:
        """The rclpy message class of :attr:`msgtype`."""
        from importlib import import_module

        package, _, name = self.msgtype.split("/")
        return getattr(import_module(f"{package}.msg"), name)


def _half_live(msg) -> tuple[int, float, float, float | None]:
    """A Vector3Stamped -> (stamp [ns], alpha, beta, zero sequence or None)."""
    v = msg.vector
    a, b, z = cv.vector_to_ab(msg.header.frame_id, v.x, v.y, v.z)
    return cv.stamp_ns(msg.header.stamp), a, b, z


#: role -> Transport, in the order the tools list them.
INPUTS: dict[str, Transport] = {
    t.role: t
    for t in (
        Transport(
            role="current",
            topic=cv.TOPIC_CURRENT,
            msgtype="geometry_msgs/msg/Vector3Stamped",
            live=_half_live,
            bag="vector_rows",
        ),
        Transport(
            role="voltage",
            topic=cv.TOPIC_VOLTAGE,
            msgtype="geometry_msgs/msg/Vector3Stamped",
            live=_half_live,
            bag="vector_rows",
        ),
        Transport(
            role="samples",
            topic=cv.TOPIC_SAMPLES,
            msgtype="std_msgs/msg/Float64MultiArray",
            live=cv.parse_samples,
            bag="batch_rows",
        ),
        Transport(
            role="truth",
            topic=cv.TOPIC_TRUTH,
            msgtype="sensor_msgs/msg/JointState",
            live=cv.parse_truth,
            bag="truth_arrays",
            measurement=False,
        ),
    )
}

#: role -> default topic.
ROLES: dict[str, str] = {role: t.topic for role, t in INPUTS.items()}
#: The default topics of every input, measurements first.
INPUT_TOPICS: list[str] = [t.topic for t in INPUTS.values()]


def waiting_hint() -> str:
    """What the estimator waits for, by topic (the diagnostics' STALE line)."""
    return f"{cv.TOPIC_CURRENT} + {cv.TOPIC_VOLTAGE} or {cv.TOPIC_SAMPLES}"


def parse_roles(items: list[str]) -> dict[str, str]:
    """``ROLE=TOPIC`` items as {role: topic}; ValueError (one line) on a wrong one."""
    roles: dict[str, str] = {}
    for item in items:
        role, sep, topic = item.partition("=")
        if not sep or not topic or role not in INPUTS:
            raise ValueError(
                f"--topic {item!r}: use ROLE=TOPIC with ROLE one of {', '.join(INPUTS)}"
            )
        roles[role] = topic
    return roles
