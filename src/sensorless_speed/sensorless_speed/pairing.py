"""Pairing of current and voltage samples that arrive as separate messages.

Samples are matched by their exact stamp in integer nanoseconds. Unmatched
samples wait in a bounded buffer; when it is full the oldest waiting sample is
dropped and counted, so memory stays bounded whatever the input does.
"""

from __future__ import annotations

from collections import OrderedDict


class StampPairer:
    """Match two streams ("a" and "b") by exact stamp.

    Parameters
    ----------
    capacity : int
        Most samples waiting per stream.
    """

    def __init__(self, capacity: int = 1000):
        if capacity < 1:
            raise ValueError("capacity must be >= 1")
        self.capacity = capacity
        self._wait: dict[str, OrderedDict[int, tuple]] = {"a": OrderedDict(), "b": OrderedDict()}
        self.paired = 0
        self.dropped = 0  # samples evicted without a partner

    def add(self, stream: str, stamp_ns: int, value: tuple) -> tuple[int, tuple, tuple] | None:
        """Add a sample; returns (stamp_ns, value_a, value_b) when it completes a pair."""
        other = self._wait["b" if stream == "a" else "a"]
        partner = other.pop(stamp_ns, None)
        if partner is not None:
            self.paired += 1
            return (stamp_ns, value, partner) if stream == "a" else (stamp_ns, partner, value)
        mine = self._wait[stream]
        if stamp_ns in mine:  # a duplicate stamp replaces the waiting one
            self.dropped += 1
        mine[stamp_ns] = value
        if len(mine) > self.capacity:
            mine.popitem(last=False)
            self.dropped += 1
        return None

    @property
    def pending(self) -> int:
        """Samples waiting for a partner."""
        return len(self._wait["a"]) + len(self._wait["b"])

    def take(self, stream: str) -> list[tuple[int, tuple]]:
        """Remove and return the samples of ``stream`` waiting for a partner, oldest first."""
        mine = self._wait[stream]
        out = list(mine.items())
        mine.clear()
        return out

    def clear(self) -> int:
        """Drop every waiting sample (counted); returns how many."""
        n = self.pending
        self.dropped += n
        for d in self._wait.values():
            d.clear()
        return n
