"""Which sample stamps belong to the run: outliers, gaps and new time bases.

On a real bus a single bad stamp (a counter glitch, a wrapped clock, a bit
flip) is far more likely than a real restart, so a stamp that jumps is not
believed at once. With t_last the newest stamp of the current time base:

- a stamp with -reset_jump <= t - t_last <= limit belongs to the base (later
  ones advance it; earlier ones and duplicates the estimator rejects as out
  of order). limit = min(reset_jump, MAX_PERIODS x the nominal period) once the
  nominal period is known (before that, reset_jump);
- any other stamp is an outlier: the sample is rejected and counted
  (``stamps_outlier``), the estimate untouched. Outliers that follow each other
  in order (each within limit of the one before) are a candidate time base;
- when ``confirm`` consecutive samples agree on a candidate, it becomes the
  time base: its last sample is used, the earlier ``confirm - 1`` stay counted
  as outliers. If the jump from t_last exceeds reset_jump the estimator resets
  once (a bag loop, a simulation restart, a drive reboot); a shorter forward
  jump is a gap in the data (counted as missing samples), with no reset.

The live node and the offline tools run this same class through
:class:`~sensorless_speed.session.EstimationSession`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: A forward step beyond this many nominal periods is a jump, not a gap in order.
MAX_PERIODS = 20.0


@dataclass
class NewBase:
    """A confirmed new time base at input index ``index``."""

    index: int
    jump_s: float  # from the old base's newest stamp to the candidate's first
    reset: bool  # the jump exceeds reset_jump: the estimator resets


#: Groups of at most this many stamps skip the vectorised fast path (a plain
#: loop is cheaper than numpy's per-call cost for a few samples; same result).
SMALL_GROUP = 24


class StampGuard:
    """Sequential stamp classification (module docstring).

    Parameters
    ----------
    reset_jump_ns : int
        Jumps beyond this [ns], once confirmed, reset the estimator.
    confirm : int
        Consecutive consistent samples that confirm a new time base.
    """

    def __init__(self, reset_jump_ns: int, confirm: int = 3):
        self.reset_jump_ns = int(reset_jump_ns)
        self.confirm = max(1, int(confirm))
        self.base_last: int | None = None
        self._cand_first: int | None = None
        self._cand_last: int | None = None
        self._cand_n = 0

    def _limit(self, nominal_ns: float | None) -> int:
        if nominal_ns is None or nominal_ns <= 0:
            return self.reset_jump_ns
        return int(min(self.reset_jump_ns, MAX_PERIODS * nominal_ns))

    def classify(
        self, ns: np.ndarray, ok: np.ndarray | None = None, nominal_ns: float | None = None
    ) -> tuple[np.ndarray, list[NewBase]]:
        """Outlier mask and confirmed new time bases for stamps ``ns`` (int64).

        ``ok`` marks stamps that could be read at all (others are skipped).
        """
        n = ns.shape[0]
        outlier = np.zeros(n, dtype=bool)
        if n == 0:
            return outlier, []
        limit = self._limit(nominal_ns)
        # The common case, all in order with plausible steps: no per-sample work
        # (for a few samples the loop below is cheaper than the numpy calls).
        if (
            n > SMALL_GROUP
            and self._cand_n == 0
            and self.base_last is not None
            and (ok is None or ok.all())
        ):
            steps = np.diff(ns, prepend=self.base_last)
            if bool(np.all((steps > 0) & (steps <= limit))):
                self.base_last = int(ns[-1])
                return outlier, []
        events: list[NewBase] = []
        back = -self.reset_jump_ns
        for k, s in enumerate(ns.tolist()):
            if ok is not None and not ok[k]:
                continue
            if self.base_last is None:
                self.base_last = s
                continue
            d = s - self.base_last
            if back <= d <= limit:
                if d > 0:
                    self.base_last = s
                    self._cand_n = 0
                continue
            if self._cand_n and 0 < s - self._cand_last <= limit:
                self._cand_n += 1
                self._cand_last = s
            else:
                self._cand_n, self._cand_first, self._cand_last = 1, s, s
            if self._cand_n >= self.confirm:
                jump = self._cand_first - self.base_last
                events.append(NewBase(k, jump / 1e9, abs(jump) > self.reset_jump_ns))
                self.base_last = s
                self._cand_n = 0
            else:
                outlier[k] = True
        return outlier, events

    def reset(self) -> None:
        """Forget the time base (the next stamp starts a new one)."""
        self.base_last = None
        self._cand_n = 0
