"""bag_recorder: records the suite's topics into a rosbag2 bag (rosbags writer).

Messages are taken serialized (no decode/encode) and written with the
message's own header stamp as bag time (batches: the first row's time; /clock:
its time), so that recording the same seeded scenario twice gives identical
bags. On SIGINT/SIGTERM, at the end of the input (``stop_after_idle``), or when
the node is destroyed, the bag is flushed and closed with its metadata.yaml.
An existing bag is never overwritten unless ``overwrite`` is true.

Crash safety (SIGKILL, power loss), either storage: every half
``checkpoint_period`` (and once at start) the recorder puts what it has on
disk, fsynced: mcap closes its pending chunk (a file cut anywhere keeps its
complete chunks), sqlite3 commits; both rewrite metadata.yaml. A crash during
a checkpoint loses what the previous one did not save, so checkpoints come at
half the period: a killed recording loses less than ``checkpoint_period`` of
messages as long as a checkpoint takes less than half of it (the diagnostics
report the slowest since the last report, and warn when one did not);
speed_validate and bag_player read such a bag from its complete messages,
``bag_reindex`` finalises it. A write error (disk full) ends the recording
with one error line and exit code 2; what was on disk at the last checkpoint
stays readable.
"""

from __future__ import annotations

import shutil
import sqlite3
import struct
import time
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.serialization import deserialize_message
from sensorless_speed.params import ParameterError
from std_msgs.msg import Float64MultiArray

from .. import bag as bg
from .. import convert as cv
from .common import OK, WARN, SuiteNode, data_qos, diagnostic_array, run

DEFAULTS: dict[str, Any] = {
    "output": "",
    "storage": "mcap",
    "topics": [t for t in bg.SUITE_TOPICS if t not in (cv.TOPIC_CLOCK,)],
    "overwrite": False,
    "compress": False,
    "qos_depth": 1000,
    "stop_after_idle": 0.0,
    "checkpoint_period": 1.0,
}

_CLOCK = struct.Struct("<iI")
#: what a full disk or a failing device raises from the writers
WRITE_ERRORS = (OSError, sqlite3.Error)


def _stamp_of(topic: str, msgtype: str):
    """How to get a deterministic bag time from a serialized message of this topic."""
    if msgtype == "std_msgs/msg/Float64MultiArray":

        def batch_time(raw: bytes) -> int | None:
            msg = deserialize_message(raw, Float64MultiArray)
            return cv.sec_to_ns(msg.data[0]) if len(msg.data) else None

        return batch_time
    if msgtype == "rosgraph_msgs/msg/Clock":

        def clock_time(raw: bytes) -> int:
            sec, nsec = _CLOCK.unpack_from(raw, 4)
            return sec * 1_000_000_000 + nsec

        return clock_time
    return bg.header_stamp_ns


def _type_class(msgtype: str):
    pkg, _, name = msgtype.split("/")
    module = __import__(f"{pkg}.msg", fromlist=[name])
    return getattr(module, name)


class BagRecorderNode(SuiteNode):
    """See the module docstring."""

    def __init__(self, **kwargs: Any):
        super().__init__("bag_recorder", DEFAULTS, **kwargs)
        tree = self.param_tree()
        out = tree.get("output")
        if not isinstance(out, str) or not out:
            raise ParameterError("output must name the bag directory to create")
        storage = tree.get("storage")
        if storage not in ("mcap", "sqlite3"):
            raise ParameterError(f"storage must be mcap or sqlite3, got {storage!r}")
        topics = tree.get("topics")
        if not isinstance(topics, list) or not topics:
            raise ParameterError("topics must be a non-empty list of topic names")
        unknown = [
            t for t in topics if t.lstrip("/") not in bg.SUITE_TOPICS and t not in bg.SUITE_TOPICS
        ]
        if unknown:
            raise ParameterError(
                f"topics: {', '.join(unknown)} not a suite topic (known: "
                f"{', '.join(bg.SUITE_TOPICS)})"
            )
        self.path = Path(out)
        if self.path.exists():
            if not tree.get("overwrite"):
                raise ParameterError(
                    f"output {self.path} exists; set overwrite:=true to replace it"
                )
            shutil.rmtree(self.path)
        period = tree.get("checkpoint_period")
        if isinstance(period, bool) or not isinstance(period, (int, float)) or period < 0:
            raise ParameterError(f"checkpoint_period must be >= 0 [s], got {period!r}")
        self.writer = bg.open_writer(self.path, storage, bool(tree.get("compress")))
        self.closed = False
        self.count = 0
        self.per_topic: dict[str, int] = {}
        self.done = False
        self.exit_code = 0
        self._last_msg = time.monotonic()
        self._idle = float(tree.get("stop_after_idle") or 0.0)
        depth = int(tree.get("qos_depth") or 1000)
        self._subs = []
        for t in topics:
            key = t if t in bg.SUITE_TOPICS else t.lstrip("/")
            msgtype = bg.SUITE_TOPICS[key]
            conn = bg.add_topic(self.writer, self.resolve_topic_name(key), msgtype, depth)
            stamp = _stamp_of(key, msgtype)
            qos = data_qos(depth) if key != cv.TOPIC_DIAGNOSTICS else 50
            self.per_topic[key] = 0
            self._subs.append(
                self.create_subscription(
                    _type_class(msgtype), key, self._make_cb(conn, stamp, key), qos, raw=True
                )
            )
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0, self._diagnostics, clock=steady)
        self._period = float(period)
        # a crash during a checkpoint loses what the one before did not save:
        # two checkpoints a period keep the loss under the period
        self._interval = self._period / 2
        self._cp_wall = time.monotonic()
        self.checkpoints = 0
        #: checkpoints that took half the period or more (since start)
        self.checkpoints_slow = 0
        #: the slowest checkpoint since the last diagnostics [s]
        self.checkpoint_max_s = 0.0
        #: per topic, the stamp of its first message since the last checkpoint
        self._unsaved: dict[str, int] = {}
        if period > 0:
            self._checkpoint()
            self.create_timer(self._interval, self._checkpoint, clock=steady)
        self.pub_diag = self.create_publisher(DiagnosticArray, cv.TOPIC_DIAGNOSTICS, 10)
        self.get_logger().info(f"recording {len(topics)} topics into {self.path} ({storage})")

    def _make_cb(self, conn, stamp, key):
        def cb(raw: bytes) -> None:
            if self.closed:
                return
            try:
                ts = stamp(raw)
            except Exception:
                ts = None
            if ts is None or ts < 0:
                ts = time.time_ns()
            try:
                self.writer.write(conn, ts, raw)
            except WRITE_ERRORS as exc:
                self._fail(exc)
                return
            self.count += 1
            self.per_topic[key] += 1
            self._last_msg = now = time.monotonic()
            if self._period > 0:
                # The timer alone may run late under load: also checkpoint when a
                # topic's unsaved messages span an interval of their own stamps,
                # so that each topic loses less than checkpoint_period to a crash.
                first = self._unsaved.setdefault(key, ts)
                if ts - first >= self._interval * 1e9 or now - self._cp_wall >= self._interval:
                    self._checkpoint()

        return cb

    def _checkpoint(self) -> None:
        if self.closed:
            return
        start = self._cp_wall = time.monotonic()
        self._unsaved.clear()
        try:
            bg.checkpoint(self.writer)
        except WRITE_ERRORS as exc:
            self._fail(exc)
            return
        took = time.monotonic() - start
        self.checkpoints += 1
        self.checkpoints_slow += took >= self._interval
        self.checkpoint_max_s = max(self.checkpoint_max_s, took)

    def _fail(self, exc: Exception) -> None:
        """A write failed (disk full, I/O error): stop recording, keep what is on disk."""
        self.closed = self.done = True
        self.exit_code = 2
        why = getattr(exc, "strerror", None) or exc
        self.get_logger().error(
            f"cannot write {self.path}: {why}; recording stopped after {self.count} messages "
            "(those up to the last checkpoint are readable; "
            f"bag_reindex {self.path} finalises the bag)"
        )

    def _diagnostics(self) -> None:
        if self._idle > 0 and self.count and time.monotonic() - self._last_msg > self._idle:
            self.done = True
        level, text = (
            (OK, f"recording into {self.path}") if self.count else (WARN, "no messages yet")
        )
        slowest, self.checkpoint_max_s = self.checkpoint_max_s, 0.0
        if self._period > 0 and slowest >= self._interval:
            level, text = (
                WARN,
                f"a checkpoint took {slowest * 1e3:.0f} ms, half checkpoint_period or "
                "more: a crash may lose more than checkpoint_period",
            )
        self.pub_diag.publish(
            diagnostic_array(
                self,
                "recorder",
                level,
                text,
                {
                    "messages": self.count,
                    "bag": str(self.path),
                    "checkpoints": self.checkpoints,
                    "checkpoints_slow": self.checkpoints_slow,
                    "checkpoint_max_ms": round(slowest * 1e3, 3),
                    **{f"messages {k}": v for k, v in self.per_topic.items()},
                },
            )
        )

    def finish(self) -> None:
        """Flush and close the bag (metadata.yaml)."""
        if not self.closed:
            self.closed = True
            try:
                self.writer.close()
                bg.fsync_dir(self.path)
            except WRITE_ERRORS as exc:
                self._fail(exc)
                return
            self.get_logger().info(f"bag closed: {self.count} messages in {self.path}")

    def destroy_node(self) -> None:
        self.finish()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run(BagRecorderNode, "bag_recorder", args)


if __name__ == "__main__":
    raise SystemExit(main())
