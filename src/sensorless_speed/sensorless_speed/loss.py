"""Counting the messages a subscriber never received.

DDS does not report the loss that matters most: a reader whose history
overflows drops the oldest samples without a message-lost event (checked with
rmw_fastrtps, KEEP_LAST and KEEP_ALL alike). What it does hand over is the
publication sequence number of every sample (consecutive per publisher, from
1), so a gap in those numbers is exactly the number of samples lost between
the publisher and the taker. Where a middleware gives no sequence numbers, a
periodic topic's header stamps tell the same: a stamp gap of k periods means
k - 1 lost messages.

:class:`LossCounter` follows one topic (one publisher); the node keeps one
per topic and sums them. A sequence number that goes back (a restarted
publisher, a second one) starts a new baseline instead of counting a loss.
A message taken without its number (rclpy's events executor hands callbacks
no MessageInfo) is counted as received and closes one place of the next gap.
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: stamp gaps count only beyond this many periods (jitter of a sample clock)
STAMP_GAP_PERIODS = 1.5
#: messages before the stamp period is trusted
STAMP_LEARN = 16


@dataclass
class LossCounter:
    """Lost messages of one topic, from sequence numbers or, lacking them, stamps.

    Attributes
    ----------
    received : int
        Messages observed.
    lost : int
        Messages that a gap shows were published but never observed.
    restarts : int
        Times the sequence went back (a publisher restarted or a second one
        appeared): the count continues from the new baseline.
    """

    received: int = 0
    lost: int = 0
    restarts: int = 0
    _last_seq: int | None = None
    _unnumbered: int = 0
    _last_ns: int | None = None
    _period_ns: int = 0
    _learnt: int = 0
    _steps: list = field(default_factory=list)

    def observe(self, seq: int | None, stamp_ns: int | None = None) -> int:
        """Record one message; returns how many this one shows lost before it.

        Parameters
        ----------
        seq : int or None
            The publication sequence number (None where the middleware gives none).
        stamp_ns : int or None
            The message's header stamp [ns], used only without ``seq`` (periodic
            topics only; pass None for others).
        """
        self.received += 1
        if seq is not None and seq > 0:
            last, self._last_seq = self._last_seq, seq
            between, self._unnumbered = self._unnumbered, 0
            if last is None:
                return 0
            if seq <= last:
                self.restarts += 1
                return 0
            gap = max(0, seq - last - 1 - between)
            self.lost += gap
            return gap
        if self._last_seq is not None:  # numbers exist, this one came without
            self._unnumbered += 1
            return 0
        if stamp_ns is None:
            return 0
        return self._stamp_gap(stamp_ns)

    def _stamp_gap(self, ns: int) -> int:
        last, self._last_ns = self._last_ns, ns
        if last is None:
            return 0
        step = ns - last
        if step <= 0:  # a restart or reordering: no claim
            return 0
        if self._learnt < STAMP_LEARN:
            # the period: the median of the first steps (robust to jitter and a few losses)
            self._steps.append(step)
            self._learnt += 1
            self._period_ns = sorted(self._steps)[len(self._steps) // 2]
            return 0
        if step <= STAMP_GAP_PERIODS * self._period_ns:
            return 0
        gap = round(step / self._period_ns) - 1
        self.lost += gap
        return gap


class LossBook:
    """Loss counters by topic, plus the messages a node itself had to drop."""

    def __init__(self) -> None:
        self.topics: dict[str, LossCounter] = {}
        #: per topic, messages dropped by the node (a full queue)
        self.dropped: dict[str, int] = {}

    def counter(self, topic: str) -> LossCounter:
        c = self.topics.get(topic)
        if c is None:
            c = self.topics[topic] = LossCounter()
        return c

    def drop(self, topic: str, n: int = 1) -> None:
        """The node dropped ``n`` messages of ``topic`` it had received."""
        self.dropped[topic] = self.dropped.get(topic, 0) + n

    def lost(self, topic: str) -> int:
        """Lost on the way plus dropped by the node, for one topic."""
        c = self.topics.get(topic)
        return (c.lost if c is not None else 0) + self.dropped.get(topic, 0)

    @property
    def total(self) -> int:
        """Every message lost, on the way or in the node."""
        return sum(c.lost for c in self.topics.values()) + sum(self.dropped.values())

    def by_topic(self) -> dict[str, int]:
        """Lost per topic, every topic seen (zeros included)."""
        names = list(self.topics) + [t for t in self.dropped if t not in self.topics]
        return {t: self.lost(t) for t in names}
