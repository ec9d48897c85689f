"""bag_player: replays a rosbag2 bag onto its topics, in time order.

rate 1.0 is real time (bag time against the wall clock), N is N times faster,
0 is as fast as possible: flow-controlled, the publishers are RELIABLE
KEEP_ALL, so DDS holds the player back while its slowest KEEP_ALL subscriber
(speed_estimator, bag_recorder) has a full queue, and every 200 messages it
waits up to 20 ms for the readers' acknowledgements (so that readers rarely
fill and the topics stay in step); nothing is lost to a slow reader.

Playing starts when ``wait_for_subscribers`` subscribers (true: one, an
integer: that many, false: none) are matched and have acknowledged the first
message, at every rate. ``loop`` starts again at the end (the stamps then jump
back, which a speed_estimator answers with a reset); ``start_offset`` skips
the first seconds of the bag; ``topics`` filters (default the measurement and
truth topics; ``[all]`` for every topic); ``publish_clock`` publishes the bag
time on /clock. Messages are published serialized, as recorded. Progress is
logged every 10 %. A bag whose recorder crashed (no index) or that was cut is
played from its complete messages, with one warning line.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock as ClockMsg
from sensorless_speed.params import ParameterError

from .. import bag as bg
from .. import convert as cv
from ..inputs import INPUT_TOPICS
from .bag_recorder import _type_class
from .common import (
    OK,
    SubscriberGate,
    SuiteNode,
    data_qos,
    diagnostic_array,
    input_qos,
    run,
    subscriber_wait,
)

#: messages published at rate 0 between waits for every reader's acknowledgement
IN_FLIGHT = 200

DEFAULTS: dict[str, Any] = {
    "bag": "",
    "rate": 1.0,
    "loop": False,
    "start_offset": 0.0,
    "topics": list(INPUT_TOPICS),
    "publish_clock": False,
    "wait_for_subscribers": True,
    "qos_depth": 1000,
}


class BagPlayerNode(SuiteNode):
    """See the module docstring."""

    def __init__(self, **kwargs: Any):
        super().__init__("bag_player", DEFAULTS, **kwargs)
        tree = self.param_tree()
        path = Path(str(tree.get("bag") or ""))
        if not str(tree.get("bag") or ""):
            raise ParameterError("bag must name the rosbag2 directory to play")
        rate = tree.get("rate")
        if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not rate >= 0:
            raise ParameterError(f"rate must be >= 0, got {rate!r}")
        offset = tree.get("start_offset")
        if isinstance(offset, bool) or not isinstance(offset, (int, float)) or offset < 0:
            raise ParameterError(f"start_offset must be >= 0 [s], got {offset!r}")
        self.rate = float(rate)
        self.loop = bool(tree.get("loop"))
        self.publish_clock = bool(tree.get("publish_clock"))
        self.wait_for = subscriber_wait(tree)
        # Default: the measurements and the truth, not the recorded estimator
        # outputs (which would clash with a live estimator); ["all"] plays all.
        wanted = [t for t in (tree.get("topics") or []) if t]
        if "all" in wanted:
            wanted = []
        try:
            reader = bg.open_bag(path)
        except bg.BagError as exc:
            raise ParameterError(f"bag {exc}") from None
        if reader.warning():
            # a recorder that crashed: play every complete message, and say so once
            self.get_logger().warning(reader.warning())
        self.reader = reader
        depth = int(tree.get("qos_depth") or 1000)
        self.pubs = {}
        conns = []
        for c in reader.connections:
            short = c.topic.lstrip("/")
            if wanted and c.topic not in wanted and short not in wanted:
                continue
            try:
                cls = _type_class(c.msgtype)
            except (ImportError, AttributeError, ValueError):
                self.get_logger().warning(f"skipping {c.topic}: type {c.msgtype} not available")
                continue
            if short == cv.TOPIC_DIAGNOSTICS:
                qos = 50
            else:  # as fast as possible is as fast as the readers take: KEEP_ALL
                qos = input_qos(0) if self.rate == 0 else data_qos(depth)
            if c.topic not in self.pubs:
                self.pubs[c.topic] = self.create_publisher(cls, c.topic, qos)
            conns.append(c)
        if not conns:
            raise ParameterError(f"bag {path}: no topic to play (topics filter {wanted})")
        self.conns = conns
        self.total = sum(c.msgcount for c in conns)
        self.start_ns = reader.start_time + int(float(offset) * 1e9)
        self.pub_clock = (
            self.create_publisher(ClockMsg, cv.TOPIC_CLOCK, 10) if self.publish_clock else None
        )
        self.pub_diag = self.create_publisher(DiagnosticArray, cv.TOPIC_DIAGNOSTICS, 10)
        self.played = 0
        self.loops = 0
        self.done = False
        self.exit_code = 0
        self._it = None
        self._pending = None
        self._waiting = self.wait_for > 0
        self._gate = SubscriberGate(self.wait_for)
        if self._waiting:
            self.get_logger().info(
                f"waiting for {self.wait_for} subscriber(s) before playing (wait_for_subscribers)"
            )
        self._next_report = 0.1
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.002, self._tick, clock=steady)
        self.create_timer(1.0, self._diagnostics, clock=steady)
        self.get_logger().info(
            f"playing {self.total} messages on {len(self.pubs)} topics from {path} at rate "
            f"{self.rate:g}{' (loop)' if self.loop else ''}"
        )

    def _restart(self) -> None:
        self._it = self.reader.messages(connections=self.conns, start=self.start_ns)
        self.wall0 = time.monotonic()

    def _tick(self) -> None:
        if self.done:
            return
        if self._waiting:
            if not self._gate.ready(max(p.get_subscription_count() for p in self.pubs.values())):
                return
            # the first message, then its acknowledgement: the readers know us
            self._restart()
            self._pending = next(self._it, None)
            if self._pending is not None:
                conn, _ts, raw = self._pending
                self.pubs[conn.topic].publish(raw)
                self._pending = None
                self.played += 1
            self._gate.confirm(list(self.pubs.values()), self.get_logger())
            self._waiting = False
            self.wall0 = time.monotonic()
            self.get_logger().info("subscribers matched and acknowledged: playing")
        if self._it is None:
            self._restart()
        t_start = time.monotonic()
        while time.monotonic() - t_start < 0.05:
            if self._pending is None:
                self._pending = next(self._it, None)
                if self._pending is None:
                    if self.loop:
                        self.loops += 1
                        self.get_logger().info(f"end of bag: loop {self.loops}")
                        self._restart()
                        continue
                    self._finish()
                    return
            conn, ts, raw = self._pending
            if self.rate > 0:
                due = self.wall0 + (ts - self.start_ns) / 1e9 / self.rate
                if time.monotonic() < due:
                    break
            try:
                self.pubs[conn.topic].publish(raw)
            except RCLError:
                # a KEEP_ALL reader stayed full beyond DDS's blocking time: the
                # same message again at the next tick
                break
            if self.pub_clock is not None:
                msg = ClockMsg()
                msg.clock = cv.time_msg(ts)
                self.pub_clock.publish(msg)
            self._pending = None
            self.played += 1
            if self.rate == 0 and self.played % IN_FLIGHT == 0:
                # A short wait for the readers' acknowledgements every IN_FLIGHT
                # messages keeps the player near the pace readers take, so that they
                # rarely fill up: a full KEEP_ALL reader refuses a message and takes it
                # again only at DDS's next heartbeat (seconds), while the other topics
                # run on (pairs drift apart). KEEP_ALL makes a full reader cost time,
                # never messages.
                for p in self.pubs.values():
                    p.wait_for_all_acked(Duration(seconds=0.02))
        frac = self.played / max(self.total, 1) - self.loops
        if frac >= self._next_report:
            self.get_logger().info(f"played {100 * frac:.0f} % ({self.played} messages)")
            self._next_report += 0.1

    def _finish(self) -> None:
        # Reliable delivery needs the writers alive until the readers acknowledged;
        # a KEEP_ALL reader that was full acknowledges at DDS's next heartbeat
        # (seconds), so wait as long as readers are there and keep acknowledging.
        waiting = list(self.pubs.values())
        give_up = time.monotonic() + 60.0
        while waiting and time.monotonic() < give_up:
            waiting = [
                p
                for p in waiting
                if p.get_subscription_count() > 0
                and not p.wait_for_all_acked(Duration(seconds=1.0))
            ]
        if waiting:
            self.get_logger().warning(
                f"{len(waiting)} topic(s) not acknowledged by their readers within 60 s"
            )
        self.get_logger().info(f"finished: {self.played} messages played")
        self.done = True

    def _diagnostics(self) -> None:
        self.pub_diag.publish(
            diagnostic_array(
                self,
                "player",
                OK,
                "playing",
                {
                    "messages_played": self.played,
                    "loops": self.loops,
                    "messages_in_bag": self.total,
                },
            )
        )

    def destroy_node(self) -> None:
        self.reader.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run(BagPlayerNode, "bag_player", args)


if __name__ == "__main__":
    raise SystemExit(main())
