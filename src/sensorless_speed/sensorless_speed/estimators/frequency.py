"""Rotation rates of the current and voltage vectors, tracked by a type-2 law: needs only n_p.

In steady state every stator quantity rotates at omega_e: the current and the
voltage (at no load almost the back-EMF). Each signal has its sensor offset
removed, passes a positive-sequence filter centred at the estimated speed,
and yields its rotation rate from the phase increment between successive
filtered samples, exact for a rotating vector at any sample rate below
Nyquist. The rates are fused by their signal-to-noise ratios (the inverse
variances of the angles they come from); a signal gets no weight when it is
within min_snr of its noise, and with neither above it the estimate is held.
So the method works at no load (the current is noise, the voltage carries the
speed), under load, and on the current alone when no voltage is measured.

The fused rate and its variance feed a type-2 speed law (speed and
acceleration: no lag on a ramp) whose bandwidth comes from the signals unless
``estimator.gain`` fixes it; ``frequency_rls`` fits a straight line through
the rates by weighted least squares instead. Equations, discretisation and
the bandwidth rule: :mod:`sensorless_speed.tracking`, the one implementation
of these laws (compiled by :mod:`sensorless_speed.kernels` when numba is
there, run as it is otherwise).

The regression handed to the base class is psi = the fused rate [rad/s,
mechanical], phi = 1 on excited samples (0 otherwise), so that the running
variance and the residual mean what they mean for the other methods.
"""

from __future__ import annotations

import numpy as np

from .. import kernels, tracking
from .tracked import TrackedEstimator


class FrequencyEstimator(TrackedEstimator):
    """SNR-weighted rotation rates of the current and voltage, type-2 tracking law."""

    method = "frequency"
    #: Straight-line least squares instead of the alpha-beta tracker.
    rls = False

    def _reset_regression(self) -> None:
        self._ch = [tracking.fresh_channel(), tracking.fresh_channel()]
        self._ns = [tracking.fresh_noise(), tracking.fresh_noise()]
        self._cb = tracking.fresh_comb()
        self._hist = np.zeros(tracking.COMB_SAMPLES)
        self._reset_tracker()

    # -- what the diagnostics show --------------------------------------------
    @property
    def offsets(self) -> tuple[float, float, float, float]:
        """Estimated offsets (i_alpha [A], i_beta [A], v_alpha [V], v_beta [V])."""
        ci, cv = self._ch
        return ci[0], ci[1], cv[0], cv[1]

    @property
    def rate_ripple(self) -> float:
        """Amplitude of the signals' rotation-rate ripple at the electrical frequency
        [rad/s mechanical] that the canceller takes out (:func:`tracking.ripple_step`):
        its phasor |c| times |1 + j omega_e T|, what the channels' filter (memory T)
        takes off a ripple at omega_e before the rates show it. 0 where it is off."""
        w_c = self.motor.n_p * self._tr[tracking.TR_FAST_OMEGA]
        T = tracking.filter_memory(self.params.filter_T, w_c)
        return float(
            np.hypot(self._cb[tracking.CB_RIPPLE_RE], self._cb[tracking.CB_RIPPLE_IM])
            * np.hypot(1.0, w_c * T)
        )

    def diagnostics(self) -> dict[str, float]:
        """The bandwidth in use [1/s], the estimated offsets [A, V] and the
        amplitude of the rates' ripple at the electrical frequency that the
        canceller takes out [rad/s] (0 where it is off; :attr:`rate_ripple`)."""
        ia, ib, va, vb = self.offsets
        return {
            "bandwidth": self.bandwidth,
            "offset_i_alpha": ia,
            "offset_i_beta": ib,
            "offset_v_alpha": va,
            "offset_v_beta": vb,
            "rate_ripple": self.rate_ripple,
        }

    # -- kernel state -----------------------------------------------------------
    def _pack(self, st) -> None:
        super()._pack(st)
        st[kernels.CH_I : kernels.CH_I + tracking.CHANNEL] = self._ch[0]
        st[kernels.CH_V : kernels.CH_V + tracking.CHANNEL] = self._ch[1]
        st[kernels.NOISE_A : kernels.NOISE_A + tracking.NOISE] = self._ns[0]
        st[kernels.NOISE_B : kernels.NOISE_B + tracking.NOISE] = self._ns[1]
        st[kernels.COMB : kernels.COMB + tracking.COMB] = self._cb
        st[kernels.HIST : kernels.HIST + tracking.COMB_SAMPLES] = self._hist

    def _unpack(self, st) -> None:
        super()._unpack(st)

        def grab(o: int, n: int) -> tuple:
            return tuple(float(x) for x in st[o : o + n])

        self._ch = [grab(kernels.CH_I, tracking.CHANNEL), grab(kernels.CH_V, tracking.CHANNEL)]
        self._ns = [grab(kernels.NOISE_A, tracking.NOISE), grab(kernels.NOISE_B, tracking.NOISE)]
        self._cb = grab(kernels.COMB, tracking.COMB)
        self._hist = st[kernels.HIST : kernels.HIST + tracking.COMB_SAMPLES].copy()

    def _step_args(self, dt, i1, i2, v1, v2) -> tuple:
        """The arguments of :func:`tracking.frequency_step` (and the first ones of
        :func:`tracking.hybrid_step`) but its law's choice (RLS or not, its memory)."""
        p = self.params
        return (
            self._ch[0],
            self._ch[1],
            self._ns[0],
            self._ns[1],
            self._tr,
            self._hist,
            self._cb,
            dt,
            i1,
            i2,
            v1,
            v2,
            p.filter_T,
            p.offset_tau,
            self.motor.n_p,
            p.min_snr**2,
            p.noise_tau,
            p.min_current * p.min_current,
            p.min_voltage * p.min_voltage,
            p.law_gain(self.method),
            p.noise_budget,
            p.min_bandwidth,
        )

    def _take_step(self, w, exc, z, ci, cv, ni, nv, tr, cb) -> tuple[float, float, bool]:
        """Keep a step's new states; the base class's (psi, phi, floor)."""
        self._ch = [ci, cv]
        self._ns = [ni, nv]
        self._tr = tr
        self._cb = cb
        self._last = (w, exc, z if exc else 0.0)
        return z, 1.0 if exc else 0.0, exc

    def _regress_step(self, t, dt, i1, i2, v1, v2) -> tuple[float, float, bool]:
        args = self._step_args(dt, i1, i2, v1, v2)
        w, exc, z, _, _, ci, cv, ni, nv, tr, cb = tracking.frequency_step(
            *args, self.rls, self.params.rls_memory(self.method)
        )
        return self._take_step(w, exc, z, ci, cv, ni, nv, tr, cb)
