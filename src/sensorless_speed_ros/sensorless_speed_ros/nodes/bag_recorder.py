"""bag_recorder: records the suite's topics into a rosbag2 bag (rosbags writer).

Messages are taken serialized (no decode/encode) and written with the
message's own header stamp as bag time (batches: the first row's time; /clock:
its time), so that recording the same seeded scenario twice gives identical
bags. On SIGINT/SIGTERM, at the end of the input (``stop_after_idle``), or when
the node is destroyed, the bag is flushed and closed with its metadata.yaml.
An existing bag is never overwritten unless ``overwrite`` is true.

Keeping up (rosbag2's recorder does the same with its message cache): the
subscription callbacks only take serialized messages (each wake-up takes
everything already waiting, up to ``drain`` a topic) and append them to a
queue; a writer thread stamps, writes and checkpoints them, so an fsync never
stops the intake. The subscriptions are RELIABLE KEEP_ALL by default
(``qos_depth`` 0): a KEEP_ALL publisher such as bag_player is then held back
by DDS instead of overrunning the recorder.

Nothing is lost silently: the publication sequence numbers that the middleware
hands each message show every gap between a publisher and the recorder
(stamps do on periodic topics where there are none), and a full queue
(``queue_limit`` messages) drops and counts. The diagnostics report
``messages_lost`` and ``lost/<topic>``, a WARN line is logged while messages
are lost, and the closing line ends with ``, L lost``.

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
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.serialization import deserialize_message
from sensorless_speed.loss import LossBook
from sensorless_speed.params import ParameterError
from std_msgs.msg import Float64MultiArray

from .. import bag as bg
from .. import convert as cv
from .common import OK, WARN, SuiteNode, diagnostic_array, input_qos, number, run

DEFAULTS: dict[str, Any] = {
    "output": "",
    "storage": "mcap",
    "topics": [t for t in bg.SUITE_TOPICS if t not in (cv.TOPIC_CLOCK,)],
    "overwrite": False,
    "compress": False,
    "qos_depth": 0,
    "stop_after_idle": 0.0,
    "checkpoint_period": 1.0,
    "queue_limit": 200_000,
    "drain": 1000,
}

#: topics whose header stamps are periodic (loss from stamp gaps without sequence numbers)
_PERIODIC = (cv.TOPIC_CURRENT, cv.TOPIC_VOLTAGE, cv.TOPIC_TRUTH)
#: how long the writer thread sleeps when its queue is empty [s]
_IDLE_SLEEP = 0.002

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
        period = tree.get("checkpoint_period")
        if isinstance(period, bool) or not isinstance(period, (int, float)) or period < 0:
            raise ParameterError(f"checkpoint_period must be >= 0 [s], got {period!r}")
        depth = number(tree, "qos_depth", int, 0)
        self._queue_limit = number(tree, "queue_limit", int, 1)
        self._drain = number(tree, "drain", int, 0)
        idle = number(tree, "stop_after_idle", float, 0)
        self.path = Path(out)
        if self.path.exists():
            if not tree.get("overwrite"):
                raise ParameterError(
                    f"output {self.path} exists; set overwrite:=true to replace it"
                )
            shutil.rmtree(self.path)
        #: the bag is closed (or a write failed): the writer thread stops
        self.closed = False
        #: callbacks queue messages (False from finish() on)
        self._accepting = True
        self.count = 0
        self.per_topic: dict[str, int] = {}
        self.loss = LossBook()
        self._lost_reported = 0
        self.queue_max = 0
        self.done = False
        self.exit_code = 0
        self._last_msg = time.monotonic()
        self._idle = idle
        self._queue: deque = deque()
        #: topics with more than one publisher: their sequence numbers interleave
        #: (diagnostics has one publisher per node by design)
        self._shared: set[str] = {cv.TOPIC_DIAGNOSTICS}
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
        keys = [t if t in bg.SUITE_TOPICS else t.lstrip("/") for t in topics]
        self._topic_names = {k: self.resolve_topic_name(k) for k in keys}
        # The writer lives in its own thread from the start (sqlite3 connections
        # belong to the thread that made them); a failure to open is raised here.
        self._opened = threading.Event()
        self._open_error: BaseException | None = None
        self._conns: dict[str, Any] = {}
        self._thread = threading.Thread(
            target=self._write_loop,
            args=(storage, bool(tree.get("compress")), depth or 1000),
            name="bag_writer",
            daemon=True,
        )
        self._thread.start()
        self._opened.wait()
        if self._open_error is not None:
            raise self._open_error
        self._subs = []
        #: topic -> its subscription (a wake-up drains its own queue)
        self._sub_of: dict[str, Any] = {}
        for key in keys:
            msgtype = bg.SUITE_TOPICS[key]
            stamp = _stamp_of(key, msgtype)
            qos = input_qos(depth) if key != cv.TOPIC_DIAGNOSTICS else 50
            self.per_topic[key] = 0
            self.loss.counter(key)
            conn = self._conns[key]
            sub = self.create_subscription(
                _type_class(msgtype), key, self._make_cb(conn, stamp, key), qos, raw=True
            )
            self._subs.append((key, conn, stamp, sub))
            self._sub_of[key] = sub
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0, self._diagnostics, clock=steady)
        self.pub_diag = self.create_publisher(DiagnosticArray, cv.TOPIC_DIAGNOSTICS, 10)
        self.get_logger().info(f"recording {len(topics)} topics into {self.path} ({storage})")

    # -- intake (executor thread) -------------------------------------------------------
    def _make_cb(self, conn, stamp, key):
        periodic = key in _PERIODIC
        counter = self.loss.counter(key)
        queue = self._queue

        def take(raw: bytes, info) -> None:
            if key in self._shared:
                counter.received += 1
            else:
                seq = info.get("publication_sequence_number") if info else None
                ns = None
                if seq is None and periodic:
                    try:
                        ns = bg.header_stamp_ns(raw)
                    except struct.error:
                        ns = None
                counter.observe(seq, ns)
            if len(queue) >= self._queue_limit:
                self.loss.drop(key)
                return
            queue.append((conn, key, stamp, raw))

        def cb(raw: bytes, info) -> None:
            if not self._accepting:
                return
            take(raw, info)
            sub = self._sub_of[key]
            # one wake-up takes what is already waiting (its cost is per wake-up)
            with sub.handle:
                for _ in range(self._drain):
                    taken = sub.handle.take_message(sub.msg_type, True)
                    if taken is None:
                        break
                    take(*taken)
            if key != cv.TOPIC_DIAGNOSTICS:  # diagnostics (its own too) do not keep it busy
                self._last_msg = time.monotonic()
            n = len(queue)
            if n > self.queue_max:
                self.queue_max = n

        return cb

    def _take_waiting(self) -> None:
        """Everything still waiting in the readers (at the end of the recording)."""
        for *_, sub in self._subs:
            cb = sub.callback
            while True:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    break
                cb(*taken)

    # -- storage (writer thread) ----------------------------------------------------------
    def _write_loop(self, storage: str, compress: bool, depth: int) -> None:
        try:
            self.writer = bg.open_writer(self.path, storage, compress)
            for key, name in self._topic_names.items():
                self._conns[key] = bg.add_topic(self.writer, name, bg.SUITE_TOPICS[key], depth)
            if self._period > 0:
                self._checkpoint()
        except BaseException as exc:  # raised again by __init__, in the node's thread
            self._open_error = exc
            return
        finally:
            self._opened.set()
        self._write_queue()
        if not self.closed:
            self.closed = True
            try:
                self.writer.close()
                bg.fsync_dir(self.path)
            except WRITE_ERRORS as exc:
                self._fail(exc)

    def _write_queue(self) -> None:
        queue = self._queue
        interval_ns = self._interval * 1e9
        while not self.closed:
            if not queue:
                if not self._accepting:
                    return
                time.sleep(_IDLE_SLEEP)
                if self._period > 0 and time.monotonic() - self._cp_wall >= self._interval:
                    self._checkpoint()
                continue
            conn, key, stamp, raw = queue.popleft()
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
            if self._period > 0:
                # Also checkpoint when a topic's unsaved messages span an interval
                # of their own stamps: each topic loses less than checkpoint_period
                # to a crash even when the recorder runs behind the wall clock.
                first = self._unsaved.setdefault(key, ts)
                if ts - first >= interval_ns or time.monotonic() - self._cp_wall >= self._interval:
                    self._checkpoint()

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
        self._accepting = False
        self.exit_code = 2
        why = getattr(exc, "strerror", None) or exc
        self.get_logger().error(
            f"cannot write {self.path}: {why}; recording stopped after {self.count} messages "
            "(those up to the last checkpoint are readable; "
            f"bag_reindex {self.path} finalises the bag)"
        )

    # -- reporting (executor thread) -------------------------------------------------------
    def _check_publishers(self) -> None:
        for key, name in self._topic_names.items():
            if key not in self._shared and self.count_publishers(name) > 1:
                # interleaved numbers would read as gaps: this topic counts no loss by them
                self._shared.add(key)
                self.get_logger().warning(
                    f"{key} has more than one publisher: its losses cannot be counted "
                    "by sequence numbers"
                )

    def _diagnostics(self) -> None:
        self._check_publishers()
        if self._idle > 0 and self.count and time.monotonic() - self._last_msg > self._idle:
            self.done = True
        level, text = (
            (OK, f"recording into {self.path}") if self.count else (WARN, "no messages yet")
        )
        lost = self.loss.total
        new, self._lost_reported = lost - self._lost_reported, lost
        if new > 0:
            where = ", ".join(f"{k} {v}" for k, v in self.loss.by_topic().items() if v)
            level, text = WARN, f"{new} messages lost in the last second ({lost} in all: {where})"
            self.get_logger().warning(text)
        slowest, self.checkpoint_max_s = self.checkpoint_max_s, 0.0
        if self._period > 0 and slowest >= self._interval:
            level, text = (
                WARN,
                f"a checkpoint took {slowest * 1e3:.0f} ms, half checkpoint_period or "
                "more: a crash may lose more than checkpoint_period",
            )
        queue_max, self.queue_max = self.queue_max, len(self._queue)
        self.pub_diag.publish(
            diagnostic_array(
                self,
                "recorder",
                level,
                text,
                {
                    "messages": self.count,
                    "messages_lost": lost,
                    "bag": str(self.path),
                    "checkpoints": self.checkpoints,
                    "checkpoints_slow": self.checkpoints_slow,
                    "checkpoint_max_ms": round(slowest * 1e3, 3),
                    "queue_max": queue_max,
                    **{f"messages {k}": v for k, v in self.per_topic.items()},
                    **{f"lost/{k}": self.loss.lost(k) for k in self.per_topic},
                },
            )
        )

    def finish(self) -> None:
        """Take what is waiting; the writer thread writes it and closes the bag."""
        if not self._accepting and not self._thread.is_alive():
            return
        if self._accepting:
            self._take_waiting()
            self._accepting = False
        self._thread.join()
        if self.exit_code == 0:
            self.get_logger().info(
                f"bag closed: {self.count} messages in {self.path}, {self.loss.total} lost"
            )

    def destroy_node(self) -> None:
        self.finish()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run(BagRecorderNode, "bag_recorder", args)


if __name__ == "__main__":
    raise SystemExit(main())
