"""Truth matched to estimates by exact stamp, in whichever order the two arrive.

A truth sample whose estimate is among the recent ones (the last ``recent_cap``
estimates) is matched at once; one that arrives first waits (at most 10000) for the
estimate of its stamp. The error is truth - omega_hat; "error" reports the newest
stamp matched, and the squared errors sum into the window and the run.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np


class TruthMatcher:
    """Errors of the estimates against a truth stream (module docstring)."""

    def __init__(self, recent_cap: int = 20000) -> None:
        self._recent: deque[tuple[np.ndarray, np.ndarray]] = deque()
        self._recent_len = 0
        self._recent_cap = recent_cap
        self._waiting: dict[int, float] = {}
        #: a truth sample has arrived since start
        self.seen = False
        #: the error at the newest stamp matched [rad/s] (None: none yet)
        self.error_last: float | None = None
        self._error_ns: int | None = None
        self._err2_total = 0.0
        self._err_n_total = 0

    @property
    def error_rms(self) -> float | None:
        """RMS of every matched error since start (or the last reset); None: none."""
        return math.sqrt(self._err2_total / self._err_n_total) if self._err_n_total else None

    def add_truth(self, ns: int, omega: float, window) -> None:
        """A true speed sample (encoder or simulator) at stamp ns."""
        self.seen = True
        for rns, rw in reversed(self._recent):
            if rns.shape[0] and rns[0] <= ns <= rns[-1]:
                k = int(np.searchsorted(rns, ns))
                if k < rns.shape[0] and rns[k] == ns:
                    self._record(np.array([omega - rw[k]]), ns, window)
                    return
                break
        if len(self._waiting) >= 10000:
            self._waiting.pop(next(iter(self._waiting)))
        self._waiting[ns] = omega

    def match(self, acc_ns: np.ndarray, w_acc: np.ndarray, window) -> np.ndarray:
        """Errors for waiting truths that these estimates complete (NaN elsewhere); the
        estimates are kept for truths still to come."""
        err = np.full(acc_ns.shape[0], np.nan)
        if self._waiting and acc_ns.shape[0]:
            keys = np.fromiter(self._waiting.keys(), dtype=np.int64)
            k = np.searchsorted(acc_ns, keys)
            k = np.minimum(k, acc_ns.shape[0] - 1)
            hit = acc_ns[k] == keys
            if hit.any():
                vals = np.array([self._waiting.pop(int(key)) for key in keys[hit]])
                e = vals - w_acc[k[hit]]
                err[k[hit]] = e
                self._record(e, int(keys[hit].max()), window, float(e[np.argmax(keys[hit])]))
        if acc_ns.shape[0]:
            self._recent.append((acc_ns, w_acc))
            self._recent_len += acc_ns.shape[0]
            while self._recent_len - self._recent[0][0].shape[0] >= self._recent_cap:
                self._recent_len -= self._recent.popleft()[0].shape[0]
        return err

    def _record(self, e: np.ndarray, newest_ns: int, window, newest: float | None = None) -> None:
        # "error" reports the newest stamp matched, whatever the arrival order.
        if self._error_ns is None or newest_ns >= self._error_ns:
            self._error_ns = newest_ns
            self.error_last = float(e[-1]) if newest is None else newest
        s = float(np.dot(e, e))
        window.err2_sum += s
        window.err_n += e.shape[0]
        self._err2_total += s
        self._err_n_total += e.shape[0]

    def reset(self) -> None:
        """Forget the estimates, the waiting truths and the run's errors (a new time base)."""
        self._recent.clear()
        self._recent_len = 0
        self._waiting.clear()
        self._error_ns = None
        self._err2_total = 0.0
        self._err_n_total = 0
