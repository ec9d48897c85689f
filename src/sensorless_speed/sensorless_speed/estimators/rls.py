"""Recursive least squares with forgetting on the paper's and the frequency regression.

For one unknown, RLS with forgetting is the recursive form of exponentially
weighted least squares:

    omega_hat[k] = Num[k] / Den[k],
    Num[k] = a[k] Num[k-1] + phi[k] psi[k],   Den[k] = a[k] Den[k-1] + phi[k]^2,
    a[k]   = exp(-dt[k] / forgetting_tau)   for excited samples, 1 otherwise,

with the prior Den[-1] = rls_prior, Num[-1] = rls_prior omega0; P = 1/Den is
the RLS "covariance". Forgetting only while excited is the anti-windup: when
the excitation vanishes, Den (the information) is kept instead of decaying
towards zero, so P stays bounded and the estimate does not jump when the
excitation returns. Both sums are linear recurrences with the same decay,
evaluated together as one complex recurrence (Num + j Den).

In steady state the estimate is the phi^2-weighted mean of psi/phi over the
last forgetting_tau seconds: the same fixed point as the gradient law (so
``paper_rls`` has the paper's bias and ``frequency_rls`` none), reached without
a gain to tune against the regressor's amplitude.
"""

from __future__ import annotations

import numpy as np

from ..recurrence import linear_recurrence
from .frequency import FrequencyEstimator
from .paper import PaperEstimator


class RLSMixin:
    """Replaces the gradient law of an estimator by RLS with forgetting."""

    def reset(self, omega0: float | None = None) -> None:
        super().reset(omega0)
        d0 = self.params.rls_prior
        self._info = complex(d0 * self.omega_hat, d0)  # Num + j Den

    def _law(self, dt, target, g, excited, phi) -> np.ndarray:
        p = self.params
        a = np.exp(-dt / p.forgetting_tau)
        if not excited.all():
            a = np.where(excited, a, 1.0)
        phi2 = np.where(excited, phi * phi, 0.0)
        acc = linear_recurrence(a, phi2 * target + 1j * phi2, self._info)
        self._info = complex(acc[-1]) if acc.shape[0] else self._info
        return acc.real / acc.imag

    @property
    def covariance(self) -> float:
        """P = 1 / Den, the RLS covariance (per unit noise variance)."""
        return 1.0 / self._info.imag


class PaperRLSEstimator(RLSMixin, PaperEstimator):
    """Regression (33) solved by RLS with forgetting."""

    method = "paper_rls"


class FrequencyRLSEstimator(RLSMixin, FrequencyEstimator):
    """Frequency regression solved by RLS with forgetting."""

    method = "frequency_rls"
