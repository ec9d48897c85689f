"""A live estimation session: what the speed_estimator node does, without ROS.

It takes samples as they come (halves of a pair, or batches), stamps in
integer nanoseconds, and an optional truth stream; runs the estimator with
the samples' own stamps; rejects outlier stamps and resets once on a confirmed
jump of the time base (bag loop, simulation restart; :mod:`.stamps`); matches
truth to estimates by exact stamp; and keeps the counters and windowed
statistics the diagnostics report. The offline
validator replays recorded samples through the same class, so live, replayed
and offline runs give the same omega_hat.

Counters (cumulative since start):

- ``samples_in``: samples handed to the estimator (pairs completed + batch rows);
  ``samples_in = samples_used + samples_rejected``, and the rejected are
  ``samples_nonfinite + stamps_bad + stamps_outlier`` (unreadable or out-of-range
  values, stamps out of order or duplicated, stamps that jump);
- ``samples_unpaired``: half-samples dropped from the pairing buffer without a
  partner; ``samples_pending`` wait in it;
- ``batches_malformed``: batch messages refused whole (counted by the caller);
- ``resets``: estimator resets after a confirmed jump of the time base;
- ``samples_missing``: samples that never arrived, estimated from gaps in the
  accepted stamps (a step longer than 1.5 nominal sample periods, the nominal
  period being the 10th percentile of the last 256 steps, which losses cannot
  lengthen); transport losses are invisible otherwise.

The package: :mod:`.core` (:class:`EstimationSession`), :mod:`.gaps` (samples missing
from the stamps' gaps), :mod:`.truth` (truth matched by stamp), :mod:`.diagnostics`
(the periodic report).
"""

from __future__ import annotations

from .core import Emit, EstimationSession, Output, StampEpoch, is_small_group
from .diagnostics import Window, diagnose
from .gaps import GapCounter
from .truth import TruthMatcher

__all__ = [
    "Emit",
    "EstimationSession",
    "GapCounter",
    "Output",
    "StampEpoch",
    "TruthMatcher",
    "Window",
    "diagnose",
    "is_small_group",
]
