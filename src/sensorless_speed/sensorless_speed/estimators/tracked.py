"""What the per-sample methods with the type-2 speed law share (``frequency``,
``frequency_rls``, ``flux_pll``): the tracker's state, its place in the
kernel's state vector, the bandwidth the diagnostics report, and the
per-sample path.

The law itself is :func:`sensorless_speed.tracking.tracker_step`; a method
computes its rate and calls the law in one step (``frequency_step``,
``flux_pll_step``) from :meth:`_regress_step`, which stores the law's output
in ``self._last`` for :meth:`_law_step` to hand to the base class.
"""

from __future__ import annotations

from .. import kernels, tracking
from .base import SpeedEstimator


class TrackedEstimator(SpeedEstimator):
    """A rate per sample, tracked by the type-2 law (:mod:`sensorless_speed.tracking`)."""

    #: The bandwidth reported before the law has chosen one [1/s] (None: min_bandwidth).
    idle_bandwidth: float | None = None

    def _reset_tracker(self) -> None:
        self._tr = tracking.fresh_tracker(self.omega_hat)
        #: (omega_hat, excited, rate) of the last sample's law.
        self._last: tuple[float, bool, float] = (self.omega_hat, False, 0.0)

    @property
    def bandwidth(self) -> float:
        """Bandwidth of the speed law in use [1/s]."""
        p = self.params
        if p.gain > 0.0:
            return p.gain
        used = self._tr[tracking.TR_BANDWIDTH]
        if used > 0.0:
            return used
        return p.min_bandwidth if self.idle_bandwidth is None else self.idle_bandwidth

    def _hold(self, dt: float) -> float:
        """The law over a sample that gave no rate; returns omega_hat."""
        p = self.params
        w, _, self._tr = tracking.hold_tracker(
            self._tr, dt, p.law_gain(self.method), p.min_bandwidth
        )
        return w

    def _pack(self, st) -> None:
        super()._pack(st)
        st[kernels.TRK : kernels.TRK + tracking.TRACKER] = self._tr

    def _unpack(self, st) -> None:
        super()._unpack(st)
        self._tr = tuple(float(x) for x in st[kernels.TRK : kernels.TRK + tracking.TRACKER])

    # -- the per-sample path (the array path is the same loop) ------------------
    def _update_chunk(self, t, i_ab, v_ab):
        return self._update_small(t, i_ab, v_ab)

    def _regress(self, t, dt, i1, i2, v1, v2):  # pragma: no cover - not used
        raise NotImplementedError(f"{self.method} runs per sample (sensorless_speed.tracking)")

    def _law_step(self, dt, psi, phi, floor):
        return self._last
