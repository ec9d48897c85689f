"""Rotation rates of the filtered current and voltage vectors: unbiased, needs only n_p.

In steady state every stator quantity rotates at omega_e: the current and the
voltage (at no load almost the back-EMF). Each is filtered by (11),
x_f = 1/(T p + 1) x, and its rotation rate is the phase increment between
successive filtered samples, angle(x_f[k] conj(x_f[k-1])) / (n_p dt): exact for
a rotating vector at any sample rate below Nyquist
(:func:`~sensorless_speed.regression.frequency_regression`).

The two rates are fused by their signal-to-noise ratios (|x_f|^2 over the
filtered noise power, :mod:`sensorless_speed.excitation`): the inverse
variances of the angles they come from. A signal gets no weight when its
filtered amplitude or the sample itself is within min_snr of its noise (the
second test catches a signal that has just vanished while its filtered image
still decays along a frozen direction); with neither above it the estimate is held. So the method
works at no load (the current is noise, the voltage carries the speed), under
load, and on the current alone when no voltage is measured.

The regression handed to the gradient law is normalised: psi = the fused rate
[rad/s, mechanical], phi = 1 on excited samples (0 otherwise), so that

    d omega_hat/dt = k (psi - omega_hat)

has the bandwidth k [1/s] whatever the signal amplitudes.
"""

from __future__ import annotations

import math

import numpy as np

from .. import kernels
from ..excitation import NoiseFloor
from ..regression import frequency_regression, lowpass
from .base import SpeedEstimator


class FrequencyEstimator(SpeedEstimator):
    """SNR-weighted rotation rates of the filtered current and voltage, normalised law."""

    method = "frequency"
    needs_voltage = False

    def _reset_regression(self) -> None:
        p = self.params
        self._z_f: dict[str, complex | None] = {"i": None, "v": None}  # latest filtered
        self._noise = {
            "i": NoiseFloor(p.noise_tau, p.min_current),
            "v": NoiseFloor(p.noise_tau, p.min_voltage),
        }

    def _pack(self, st) -> None:
        super()._pack(st)
        for key, zo, no in (
            ("i", kernels.ZF_I, kernels.NOISE_A),
            ("v", kernels.ZF_V, kernels.NOISE_B),
        ):
            z = self._z_f[key]
            st[zo : zo + 3] = (0.0, 0.0, 0.0) if z is None else (z.real, z.imag, 1.0)
            self._noise[key].pack(st, no)

    def _unpack(self, st) -> None:
        super()._unpack(st)
        for key, zo, no in (
            ("i", kernels.ZF_I, kernels.NOISE_A),
            ("v", kernels.ZF_V, kernels.NOISE_B),
        ):
            have = st[zo + 2] != 0.0
            self._z_f[key] = complex(float(st[zo]), float(st[zo + 1])) if have else None
            self._noise[key].unpack(st, no)

    def _channel(
        self, key: str, dt: np.ndarray, safe_dt: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Rotation rate [rad/s mechanical] and SNR of one filtered signal."""
        fresh = self._z_f[key] is None
        # A fresh filter starts at the first sample rather than at zero.
        z0 = z[0] if fresh else self._z_f[key]
        a = np.exp(-np.minimum(dt, 1e6) / self.params.filter_T)
        z_f = lowpass(np.minimum(dt, 1e6), z, self.params.filter_T, z0)
        psi, phi = frequency_regression(z_f, z0, safe_dt, self.motor)
        noise = self._noise[key].update(dt, z)
        # The sample itself must stand out of the noise: after the signal
        # vanishes, the filtered vector decays along a frozen direction (a
        # false rate 0) for several T while its amplitude is still high.
        present = (z.real * z.real + z.imag * z.imag) > self.params.min_snr**2 * noise
        # white noise of power N leaves N (1 - a) / (1 + a) after the filter
        snr = np.where(present, phi / (noise * ((1.0 - a) / (1.0 + a))), 0.0)
        rate = psi / np.where(phi > 0, phi, 1.0)
        if fresh:
            snr[0] = 0.0  # no earlier sample: no rate yet
        self._z_f[key] = complex(z_f[-1])
        return rate, snr

    def _regress(self, t, dt, i1, i2, v1, v2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = t.shape[0]
        if n == 0:
            return np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool)
        with np.errstate(all="ignore"):  # extreme stamps: masked by the gradient law
            safe_dt = np.where(dt > 0, dt, 1.0)
            rate_i, w_i = self._channel("i", dt, safe_dt, i1 + 1j * i2)
            rate_v, w_v = self._channel("v", dt, safe_dt, v1 + 1j * v2)
            thr = self.params.min_snr**2
            w_i = np.where(w_i > thr, w_i, 0.0)
            w_v = np.where(w_v > thr, w_v, 0.0)
            total = w_i + w_v
            excited = total > 0
            psi = np.where(
                excited, (w_i * rate_i + w_v * rate_v) / np.where(excited, total, 1.0), 0.0
            )
        return psi, excited.astype(float), excited

    def _channel_step(self, key: str, dt: float, safe_dt: float, z: complex) -> tuple[float, float]:
        """:meth:`_channel` for one sample, in floats."""
        prev = self._z_f[key]
        fresh = prev is None
        z0 = z if fresh else prev
        h = min(dt, 1e6)
        a = math.exp(-h / self.params.filter_T)
        z_f = a * z0 + (1.0 - a) * z
        w = z_f * z0.conjugate()
        phi = abs(w)
        # math.atan2, not cmath.phase: that raises OverflowError on an underflowing angle
        psi = phi * math.atan2(w.imag, w.real) / (self.motor.n_p * safe_dt)
        noise = self._noise[key].step(dt, z)
        present = (z.real * z.real + z.imag * z.imag) > self.params.min_snr**2 * noise
        snr = 0.0
        if present and not fresh:
            den = noise * ((1.0 - a) / (1.0 + a))
            snr = phi / den if den != 0.0 else (math.nan if phi == 0.0 else math.inf)
        rate = psi / (phi if phi > 0 else 1.0)
        self._z_f[key] = z_f
        return rate, snr

    def _regress_step(self, t, dt, i1, i2, v1, v2) -> tuple[float, float, bool]:
        safe_dt = dt if dt > 0 else 1.0
        rate_i, w_i = self._channel_step("i", dt, safe_dt, complex(i1, i2))
        rate_v, w_v = self._channel_step("v", dt, safe_dt, complex(v1, v2))
        thr = self.params.min_snr**2
        w_i = w_i if w_i > thr else 0.0
        w_v = w_v if w_v > thr else 0.0
        total = w_i + w_v
        if total > 0:
            return (w_i * rate_i + w_v * rate_v) / total, 1.0, True
        return 0.0, 0.0, False
