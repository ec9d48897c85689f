"""What every speed estimator shares: input checks, time steps, gradient law, output.

An estimator is a regression psi = omega phi (one per method) plus a gradient
law on it. Both are evaluated over arrays; the streaming use (one sample or
one batch at a time) is the same code called on short arrays with the state
carried over, so live, replayed and offline runs of the same samples agree to
rounding.

Gradient law, paper equation (34), with an optional normalisation n(phi):

    d omega_hat/dt = k n(phi) phi (psi - omega_hat phi)

Between two samples the regression is held at the newer sample's values, so
the law is linear with constant coefficients over each step and has the exact
solution

    omega_hat[k] = omega_hat[k-1] + (1 - exp(-g dt)) (psi/phi - omega_hat[k-1]),
    g = k n(phi) phi^2,

which is stable for any gain and step and is evaluated for all samples at once
by :func:`~sensorless_speed.recurrence.linear_recurrence`.

Input policy (counted, never raised, never NaN out):
- a sample with a non-finite time, current or voltage is rejected;
- a sample whose stamp is not later than every earlier accepted stamp is
  rejected (duplicates, reordering; a caller that wants a reset on a jump
  backwards calls :meth:`SpeedEstimator.reset`);
- a sample whose |phi| <= min_excitation carries no information: it advances
  time but the estimate is held ("unexcited").
Rejected samples get the last estimate in the output arrays.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ..params import EstimatorParams, MotorParams
from ..recurrence import linear_recurrence


@dataclass
class EstimateBatch:
    """Output of :meth:`SpeedEstimator.update` for n input samples.

    Attributes
    ----------
    t : ndarray (n,)
        Input stamps [s] (as given).
    omega_hat : ndarray (n,)
        Estimate after each sample [rad/s, mechanical]; held over rejected ones.
    psi, phi : ndarray (n,)
        Regressand and regressor of the method (0 where rejected).
    residual : ndarray (n,)
        psi - omega_hat phi, the equation error after the update.
    variance : ndarray (n,)
        Running variance of the instantaneous solution psi/phi around
        omega_hat [(rad/s)^2], exponentially weighted with ``variance_tau``.
    accepted : ndarray (n,) of bool
        Sample passed the input checks.
    excited : ndarray (n,) of bool
        Sample accepted and |phi| > min_excitation.
    n_nonfinite, n_bad_stamp : int
        Rejections by cause.
    """

    t: np.ndarray
    omega_hat: np.ndarray
    psi: np.ndarray
    phi: np.ndarray
    residual: np.ndarray
    variance: np.ndarray
    accepted: np.ndarray
    excited: np.ndarray
    n_nonfinite: int
    n_bad_stamp: int

    @property
    def n_in(self) -> int:
        return int(self.t.shape[0])

    @property
    def n_accepted(self) -> int:
        return int(np.count_nonzero(self.accepted))

    @property
    def n_rejected(self) -> int:
        return self.n_nonfinite + self.n_bad_stamp

    @property
    def n_unexcited(self) -> int:
        return self.n_accepted - int(np.count_nonzero(self.excited))


@dataclass
class Counters:
    """Cumulative input counters of an estimator since construction."""

    samples_in: int = 0
    accepted: int = 0
    nonfinite: int = 0
    bad_stamp: int = 0
    unexcited: int = 0
    resets: int = 0


class SpeedEstimator(ABC):
    """Base class: subclasses provide the regression and its normalisation.

    Parameters
    ----------
    motor : MotorParams
        Motor parameters (each method uses only those it needs).
    params : EstimatorParams
        Gain, initial value, excitation threshold, variance time constant.
    """

    #: Name of the method (the ``estimator.method`` parameter).
    method: str = ""

    def __init__(self, motor: MotorParams, params: EstimatorParams):
        self.motor = motor
        self.params = params
        self.counters = Counters()
        self.reset()

    # -- state ---------------------------------------------------------------
    def reset(self, omega0: float | None = None) -> None:
        """Forget all samples; start again from ``omega0`` (default params.omega0)."""
        self.omega_hat = float(self.params.omega0 if omega0 is None else omega0)
        self.variance = 0.0
        self.last_t: float | None = None
        self._reset_regression()

    def set_params(self, params: EstimatorParams) -> None:
        """Change gain or other settings on the fly; the estimate is kept."""
        if params.method != self.method:
            raise ValueError(f"{type(self).__name__} cannot switch to method {params.method!r}")
        self.params = params

    @abstractmethod
    def _reset_regression(self) -> None:
        """Forget the regression's internal state (filters)."""

    @abstractmethod
    def _regress(
        self, t: np.ndarray, dt: np.ndarray, i_ab: np.ndarray, v_ab: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """psi, phi for accepted samples; dt[0] = 0 when there was no earlier sample."""

    def _normalisation(self, phi: np.ndarray) -> np.ndarray | float:
        """n(phi) of the gradient law; 1 is the paper's plain gradient (34)."""
        return 1.0

    # -- processing ----------------------------------------------------------
    def update(self, t: np.ndarray, i_ab: np.ndarray, v_ab: np.ndarray) -> EstimateBatch:
        """Process samples in time order.

        Parameters
        ----------
        t : array (n,)
            Sample stamps [s].
        i_ab, v_ab : array (n, 2)
            Stator currents [A] and voltages [V] in the alpha-beta frame.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        i_ab = np.asarray(i_ab, dtype=float).reshape(-1, 2)
        v_ab = np.asarray(v_ab, dtype=float).reshape(-1, 2)
        n = t.shape[0]
        if i_ab.shape[0] != n or v_ab.shape[0] != n:
            raise ValueError(
                f"t, i_ab and v_ab must have the same length, got {n}, "
                f"{i_ab.shape[0]}, {v_ab.shape[0]}"
            )
        finite = np.isfinite(t) & np.isfinite(i_ab).all(axis=1) & np.isfinite(v_ab).all(axis=1)
        # A stamp must exceed every earlier finite stamp (equal, by induction,
        # to the latest accepted one); see the module docstring.
        t_fin = np.where(finite, t, -np.inf)
        prev_max = np.empty(n)
        if n:
            prev_max[0] = -np.inf if self.last_t is None else self.last_t
            np.maximum.accumulate(np.maximum(t_fin[:-1], prev_max[0]), out=prev_max[1:])
        accepted = finite & (t > prev_max)
        n_nonfinite = int(n - np.count_nonzero(finite))
        n_bad_stamp = int(np.count_nonzero(finite) - np.count_nonzero(accepted))

        idx = np.flatnonzero(accepted)
        if idx.shape[0] == n:
            ta, ia, va = t, i_ab, v_ab
        else:
            ta, ia, va = t[idx], i_ab[idx], v_ab[idx]
        dt = np.empty(idx.shape[0])
        if idx.shape[0]:
            dt[0] = 0.0 if self.last_t is None else ta[0] - self.last_t
            np.subtract(ta[1:], ta[:-1], out=dt[1:])
        psi_a, phi_a = self._regress(ta, dt, ia, va)
        excited_a = np.abs(phi_a) > self.params.min_excitation
        # Gradient law, exact per step (module docstring).
        safe_phi = np.where(excited_a, phi_a, 1.0)
        target = np.where(excited_a, psi_a / safe_phi, 0.0)
        g = np.where(excited_a, self.params.gain * self._normalisation(phi_a) * phi_a**2, 0.0)
        decay = np.exp(-g * dt)
        omega_a = linear_recurrence(decay, (1.0 - decay) * target, self.omega_hat)
        # Running variance of target around the estimate (excited samples only).
        c = np.where(excited_a, np.exp(-dt / self.params.variance_tau), 1.0)
        e2 = np.where(excited_a, (target - omega_a) ** 2, 0.0)
        var_a = linear_recurrence(c, (1.0 - c) * e2, self.variance)

        if idx.shape[0] == n:  # the common case: every sample accepted
            omega_hat, variance, psi, phi, excited = omega_a, var_a, psi_a, phi_a, excited_a
        else:  # back to the input's length, holding the estimate over rejections
            held = np.maximum.accumulate(np.where(accepted, np.arange(n), -1))
            pos = np.cumsum(accepted) - 1  # position in the accepted arrays
            omega_hat = np.full(n, self.omega_hat)
            variance = np.full(n, self.variance)
            has = held >= 0
            omega_hat[has] = omega_a[pos[held[has]]]
            variance[has] = var_a[pos[held[has]]]
            psi = np.zeros(n)
            phi = np.zeros(n)
            psi[idx] = psi_a
            phi[idx] = phi_a
            excited = np.zeros(n, dtype=bool)
            excited[idx] = excited_a

        if idx.shape[0]:
            self.omega_hat = float(omega_a[-1])
            self.variance = float(var_a[-1])
            self.last_t = float(ta[-1])
        out = EstimateBatch(
            t=t,
            omega_hat=omega_hat,
            psi=psi,
            phi=phi,
            residual=psi - omega_hat * phi,
            variance=variance,
            accepted=accepted,
            excited=excited,
            n_nonfinite=n_nonfinite,
            n_bad_stamp=n_bad_stamp,
        )
        cnt = self.counters
        cnt.samples_in += n
        cnt.accepted += out.n_accepted
        cnt.nonfinite += n_nonfinite
        cnt.bad_stamp += n_bad_stamp
        cnt.unexcited += out.n_unexcited
        return out
