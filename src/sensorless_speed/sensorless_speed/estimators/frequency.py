"""Rotation rate of the filtered current vector: unbiased, needs only n_p.

The current is filtered by (11), x_f = 1/(T p + 1) i, and the regression
psi_f = omega phi_f of :func:`~sensorless_speed.regression.frequency_regression`
is driven by a normalised gradient law,

    d omega_hat/dt = k phi_f (psi_f - omega_hat phi_f) / (phi_f^2 + eps^2),

eps = min_excitation, so that k [1/s] is the bandwidth of the estimate
whatever the current amplitude. In steady state (constant speed, rotating
current vector) the regression is exact at any sample rate below Nyquist.
"""

from __future__ import annotations

import numpy as np

from ..regression import frequency_regression, lowpass
from .base import SpeedEstimator


class FrequencyEstimator(SpeedEstimator):
    """Phase increment of the filtered current vector, normalised gradient law."""

    method = "frequency"

    def _reset_regression(self) -> None:
        self._z_f: complex | None = None  # filtered current, latest sample

    def _regress(self, t, dt, i1, i2, v1, v2) -> tuple[np.ndarray, np.ndarray]:
        n = t.shape[0]
        if n == 0:
            return np.zeros(0), np.zeros(0)
        z = i1 + 1j * i2
        fresh = self._z_f is None
        # A fresh filter starts at the first sample rather than at zero.
        z0 = z[0] if fresh else self._z_f
        with np.errstate(all="ignore"):  # extreme stamps: masked by the gradient law
            z_f = lowpass(np.minimum(dt, 1e6), z, self.params.filter_T, z0)
            safe_dt = np.where(dt > 0, dt, 1.0)
            psi, phi = frequency_regression(z_f, z0, safe_dt, self.motor)
        if fresh:
            psi[0] = phi[0] = 0.0  # no earlier sample: no rate yet
        self._z_f = complex(z_f[-1])
        return psi, phi

    def _normalisation(self, phi: np.ndarray) -> np.ndarray:
        return 1.0 / (phi**2 + self.params.min_excitation**2)
