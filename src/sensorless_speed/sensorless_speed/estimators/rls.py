"""Recursive least squares with forgetting on the paper's regression (``paper_rls``).

``frequency_rls`` is here by name only: its law, a weighted straight-line fit of
the rates (type 2), is :func:`sensorless_speed.tracking.rls_line`, run by the
frequency estimator's per-sample step.

For one unknown, RLS with forgetting is the recursive form of exponentially
weighted least squares:

    omega_hat[k] = Num[k] / Den[k],
    Num[k] = a[k] Num[k-1] + w[k] psi[k] / phi[k],   Den[k] = a[k] Den[k-1] + w[k],
    a[k]   = exp(-dt[k] / forgetting_tau)   for excited samples, 1 otherwise,

with the least-squares weights w = phi^2 normalised by S, a running geometric
mean of phi^2 with time constant forgetting_tau / 4. Within the memory the
weights are phi^2 up to a slowly varying scale, so the fixed point is the
least-squares one, sum(phi psi) / sum(phi^2): the gradient law's. But the
memory is forgetting_tau seconds whatever the signal amplitudes: with raw
phi^2 weights a high-current past would outweigh a low-current present for
ln(ratio^2) forgetting times (9 tau after a 100:1 drop), while S (in the log
domain) follows such a drop within about forgetting_tau.

with the prior Den[-1] = rls_prior, Num[-1] = rls_prior omega0; P = 1/Den is
the RLS "covariance". Forgetting only while excited is the anti-windup: when
the excitation vanishes, Den (the information) is kept instead of decaying
towards zero, so P stays bounded and the estimate does not jump when the
excitation returns. Both sums are linear recurrences with the same decay,
evaluated together as one complex recurrence (Num + j Den).

In steady state the estimate is psi/phi, the same fixed point as the
gradient law (so ``paper_rls`` has the paper's bias), reached without a gain
to tune against the regressor's amplitude.
Samples below the excitation floor are skipped: neither weight nor forgetting.
"""

from __future__ import annotations

import math

import numpy as np

from .. import kernels
from ..recurrence import linear_recurrence
from .frequency import FrequencyEstimator
from .paper import PaperEstimator


class RLSMixin:
    """Replaces the gradient law of an estimator by RLS with forgetting."""

    def reset(self, omega0: float | None = None) -> None:
        super().reset(omega0)
        d0 = self.params.rls_prior
        self._info = complex(d0 * self.omega_hat, d0)  # Num + j Den
        self._log_s: float | None = None  # ln S, the running geometric mean of phi^2

    def _pack(self, st) -> None:
        super()._pack(st)
        st[kernels.INFO], st[kernels.INFO + 1] = self._info.real, self._info.imag
        st[kernels.LOG_S] = math.nan if self._log_s is None else self._log_s

    def _unpack(self, st) -> None:
        super()._unpack(st)
        self._info = complex(float(st[kernels.INFO]), float(st[kernels.INFO + 1]))
        log_s = float(st[kernels.LOG_S])
        self._log_s = None if math.isnan(log_s) else log_s

    def _law(self, dt, target, g, excited, phi) -> np.ndarray:
        p = self.params
        a = np.exp(-dt / p.rls_memory(self.method))
        if not excited.all():
            a = np.where(excited, a, 1.0)
        w = self._weights(dt, phi, excited)
        acc = linear_recurrence(a, w * target + 1j * w, self._info)
        self._info = complex(acc[-1]) if acc.shape[0] else self._info
        return acc.real / acc.imag

    def _weights(self, dt: np.ndarray, phi: np.ndarray, excited: np.ndarray) -> np.ndarray:
        """phi^2 / S on excited samples, 0 elsewhere (module docstring)."""
        if phi.shape[0] == 0:
            return np.zeros(0)
        phi2 = np.where(excited, phi * phi, 1.0)
        log_p = np.log(phi2)
        b = np.where(excited, np.exp(-dt / (0.25 * self.params.rls_memory(self.method))), 1.0)
        start = self._log_s
        if start is None:
            first = np.flatnonzero(excited)
            if first.size == 0:
                return np.zeros(phi.shape[0])
            b[first[0]] = 0.0  # a fresh S starts at its first value
            start = 0.0
        log_s = linear_recurrence(b, np.where(excited, (1.0 - b) * log_p, 0.0), start)
        self._log_s = float(log_s[-1])
        return np.where(excited, np.exp(log_p - log_s), 0.0)

    def _law_scalar(self, dt: float, target: float, g: float, excited: bool, phi: float) -> float:
        """One sample of :meth:`_law` in floats."""
        a = math.exp(-dt / self.params.rls_memory(self.method)) if excited else 1.0
        w = self._weight_step(dt, phi, excited)
        self._info = a * self._info + (w * target + 1j * w)
        return self._info.real / self._info.imag

    def _weight_step(self, dt: float, phi: float, excited: bool) -> float:
        """One sample of :meth:`_weights` in floats."""
        phi2 = phi * phi if excited else 1.0
        if not excited:
            return 0.0  # no weight, no forgetting: S kept
        log_p = math.log(phi2) if phi2 > 0.0 else -math.inf
        if self._log_s is None:
            log_s = log_p  # a fresh S starts at its first value
        else:
            b = math.exp(-dt / (0.25 * self.params.rls_memory(self.method)))
            log_s = b * self._log_s + (1.0 - b) * log_p
        self._log_s = log_s
        try:
            return math.exp(log_p - log_s)
        except OverflowError:
            return math.inf

    @property
    def covariance(self) -> float:
        """P = 1 / Den, the RLS covariance (per unit noise variance)."""
        return 1.0 / self._info.imag


class PaperRLSEstimator(RLSMixin, PaperEstimator):
    """Regression (33) solved by RLS with forgetting."""

    method = "paper_rls"


class FrequencyRLSEstimator(FrequencyEstimator):
    """The frequency measurement fitted by a weighted straight line (type 2), see
    :func:`sensorless_speed.tracking.rls_line`."""

    method = "frequency_rls"
    rls = True
