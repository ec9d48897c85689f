"""Exact-stamp pairing of current and voltage read from a bag."""

from __future__ import annotations

import numpy as np


class WindowPairer:
    """Exact-stamp pairing of current and voltage chunks, in the current's order.

    Equal to :func:`pair_in_order` over the whole recording (the k-th current
    with a stamp pairs with the k-th voltage with it) when every partner comes
    within ``window`` messages of the other; a sample that waits longer is
    dropped as unpaired, so memory stays bounded. A pair is handed out once no
    earlier current still waits, which keeps the current's order.
    """

    def __init__(self, window: int = 400_000):
        self.window = window
        self.paired = 0
        self.seen = 0  # messages pushed (both streams)
        e = np.zeros(0, np.int64)
        self._i = (e, np.zeros((0, 2)), e)  # waiting currents: ns, xy, arrival
        self._v = (e, np.zeros((0, 2)), e)

    def push(self, i_ns, i_xy, v_ns, v_xy) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Add chunks of currents and voltages; the pairs that can be handed out."""
        arr_i = self.seen + np.arange(i_ns.shape[0])
        self.seen += i_ns.shape[0]
        arr_v = self.seen + np.arange(v_ns.shape[0])
        self.seen += v_ns.shape[0]
        a = tuple(np.concatenate(x) for x in zip(self._i, (i_ns, i_xy, arr_i)))
        b = tuple(np.concatenate(x) for x in zip(self._v, (v_ns, v_xy, arr_v)))
        return self._match(a, b, final=False)

    def finish(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The pairs still held back, at the end of the recording."""
        return self._match(self._i, self._v, final=True)

    def _match(self, a, b, final: bool):
        ii, vi = pair_in_order(a[0], b[0])
        matched = np.zeros(a[0].shape[0], dtype=bool)
        matched[ii] = True
        waiting = ~matched & (a[2] >= self.seen - self.window)
        hold = a[0].shape[0] if final or not waiting.any() else int(np.argmax(waiting))
        out = ii < hold
        keep_a = np.arange(a[0].shape[0]) >= hold
        keep_a &= matched | waiting
        used_b = np.zeros(b[0].shape[0], dtype=bool)
        used_b[vi] = True
        held_b = np.zeros(b[0].shape[0], dtype=bool)
        held_b[vi[~out]] = True  # partners of held-back currents stay with them
        keep_b = held_b | (~used_b & (b[2] >= self.seen - self.window))
        if final:
            keep_a[:] = False
            keep_b[:] = False
        self._i = tuple(x[keep_a] for x in a)
        self._v = tuple(x[keep_b] for x in b)
        ii, vi = ii[out], vi[out]
        self.paired += ii.shape[0]
        return a[0][ii], a[1][ii], b[1][vi]

    def unpaired(self, n_current: int, n_voltage: int) -> int:
        """Samples of either stream that found no partner (after :meth:`finish`)."""
        return n_current + n_voltage - 2 * self.paired


def _occurrence(ns: np.ndarray) -> np.ndarray:
    """For each stamp, how many times the same stamp came before it (0, 1, ...)."""
    order = np.argsort(ns, kind="stable")
    s = ns[order]
    new = np.ones(s.shape[0], dtype=bool)
    new[1:] = s[1:] != s[:-1]
    starts = np.flatnonzero(new)
    group = np.cumsum(new) - 1
    occ = np.empty(ns.shape[0], dtype=np.int64)
    occ[order] = np.arange(s.shape[0]) - starts[group]
    return occ


def pair_in_order(i_ns: np.ndarray, v_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices (into current, voltage) of the exact-stamp pairs, in recording order.

    The k-th current with a stamp pairs with the k-th voltage with that stamp,
    so a recording whose stamps restart (a simulation restart, a looped
    playback) keeps both runs, each in the order it was recorded.
    """
    key = np.dtype([("ns", "i8"), ("k", "i8")])
    a = np.empty(i_ns.shape[0], key)
    b = np.empty(v_ns.shape[0], key)
    a["ns"], a["k"] = i_ns, _occurrence(i_ns)
    b["ns"], b["k"] = v_ns, _occurrence(v_ns)
    _, ii, vi = np.intersect1d(a, b, assume_unique=True, return_indices=True)
    order = np.argsort(ii, kind="stable")
    return ii[order], vi[order]
