"""Samples that never arrived, from the gaps in the accepted stamps.

A step longer than 1.5 nominal sample periods counts round(step / nominal) - 1 missing
samples; the nominal period is the 10th percentile of the last 256 steps, which losses
cannot lengthen (a median would drift up under heavy loss and hide the gaps). Transport
losses are invisible otherwise.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from .. import stamps as _stamps


class GapCounter:
    """The nominal sample period and the samples missing from the gaps in the stamps."""

    def __init__(self) -> None:
        self._steps: deque[int] = deque(maxlen=256)
        #: the nominal sample period [ns] (None: too few steps yet)
        self.dt_nominal: float | None = None
        self._groups = 0

    def count(self, acc_ns: np.ndarray, last_ns: int | None) -> int:
        """Samples missing before and between the accepted stamps ``acc_ns`` (in order),
        ``last_ns`` the newest stamp before them (None: none)."""
        if acc_ns.shape[0] <= _stamps.SMALL_GROUP:  # a few samples: plain integers, no numpy calls
            prev = last_ns
            steps_l = []
            for x in acc_ns.tolist():
                if prev is not None:
                    steps_l.append(x - prev)
                prev = x
            if not steps_l:
                return 0
            self._steps.extend(steps_l)
            self._update_nominal(len(steps_l))
            nom = self.dt_nominal
            if nom and nom > 0:
                return sum(round(d / nom) - 1 for d in steps_l if d > 1.5 * nom)
            return 0
        steps = np.diff(acc_ns) if last_ns is None else np.diff(acc_ns, prepend=last_ns)
        self._steps.extend(steps[-256:].tolist())
        self._update_nominal(steps.shape[0])
        nom = self.dt_nominal
        if nom and nom > 0:
            big = steps[steps > 1.5 * nom]
            if big.shape[0]:
                return int(np.sum(np.rint(big / nom) - 1))
        return 0

    def _update_nominal(self, n_steps: int) -> None:
        self._groups += 1
        if self.dt_nominal is None or self._groups % 16 == 0 or n_steps >= 64:
            if len(self._steps) >= 8:
                steps_all = np.fromiter(self._steps, dtype=np.int64)
                self.dt_nominal = float(np.percentile(steps_all, 10))

    def reset(self) -> None:
        """Forget the timeline (a new time base)."""
        self._steps.clear()
        self.dt_nominal = None
