"""The paper's estimator: regression (33) with the gradient law (34).

Needs only L, lambda_m and n_p. Exact when the voltage is aligned with the
back-EMF; otherwise biased (see :func:`~sensorless_speed.regression.paper_steady_state_estimate`).

(33) divides by the current and voltage amplitudes, so a sample carries
information only when both stand out of their noise by min_snr
(:mod:`sensorless_speed.excitation`); otherwise the estimate is held.
"""

from __future__ import annotations

import math

import numpy as np

from .. import kernels
from ..excitation import NoiseFloor
from ..regression import paper_regression
from .base import SpeedEstimator


class PaperEstimator(SpeedEstimator):
    """psi = a_v sin(phi_i), phi = n_p (lambda_m sin(phi_i) - a_i L), law (34)."""

    method = "paper"

    def _reset_regression(self) -> None:
        p = self.params
        self._noise_i = NoiseFloor(p.noise_tau, p.min_current)
        self._noise_v = NoiseFloor(p.noise_tau, p.min_voltage)

    def _pack(self, st) -> None:
        super()._pack(st)
        self._noise_i.pack(st, kernels.NOISE_A)
        self._noise_v.pack(st, kernels.NOISE_B)

    def _unpack(self, st) -> None:
        super()._unpack(st)
        self._noise_i.unpack(st, kernels.NOISE_A)
        self._noise_v.unpack(st, kernels.NOISE_B)

    def _regress(self, t, dt, i1, i2, v1, v2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        psi, phi = paper_regression(i1, i2, v1, v2, self.motor)
        thr = self.params.min_snr**2
        with np.errstate(all="ignore"):
            n_i = self._noise_i.update(dt, i1 + 1j * i2)
            n_v = self._noise_v.update(dt, v1 + 1j * v2)
            excited = (i1 * i1 + i2 * i2) > thr * n_i
            excited &= (v1 * v1 + v2 * v2) > thr * n_v
        return psi, phi, excited

    def _regress_step(self, t, dt, i1, i2, v1, v2) -> tuple[float, float, bool]:
        m = self.motor
        a_i = math.sqrt(i1 * i1 + i2 * i2)
        a_v = math.sqrt(v1 * v1 + v2 * v2)
        S = i2 * v1 - i1 * v2
        if a_i > 0 and a_v > 0:
            psi = S / a_i
            phi = psi / a_v
        else:
            psi = phi = 0.0
        phi = (phi * m.lambda_m - a_i * m.L) * m.n_p
        thr = self.params.min_snr**2
        n_i = self._noise_i.step(dt, complex(i1, i2))
        n_v = self._noise_v.step(dt, complex(v1, v2))
        excited = (i1 * i1 + i2 * i2) > thr * n_i and (v1 * v1 + v2 * v2) > thr * n_v
        return psi, phi, excited
