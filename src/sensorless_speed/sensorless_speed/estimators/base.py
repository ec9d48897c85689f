"""What every speed estimator shares: input checks, time steps, gradient law, output.

An estimator is a regression psi = omega phi (one per method), a mask of the
samples that carry information (each method's physical excitation floor, see
:mod:`sensorless_speed.excitation`), plus a gradient law on it. Both are
evaluated over arrays; the streaming use (one sample or one batch at a time)
is the same code called on short arrays with the state carried over, so live,
replayed and offline runs of the same samples agree to rounding.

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
- a sample with a non-finite time, or a current or voltage that is non-finite
  or at least MAX_INPUT in magnitude, is rejected ("non-finite");
- a sample whose stamp is not later than every earlier accepted stamp is
  rejected (duplicates, reordering; a caller that wants a reset on a jump
  backwards calls :meth:`SpeedEstimator.reset`);
- a sample below the method's excitation floor (its signals within their own
  noise) carries no information: it advances time but the estimate is held
  ("unexcited").
Rejected samples get the last estimate in the output arrays.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from .. import kernels as _kernels
from ..kernels import MAX_INPUT, MAX_STEP
from ..methods import METHODS
from ..params import EstimatorParams, MotorParams, ParameterError
from ..recurrence import linear_recurrence
from ..tracking import MAX_SPEED, angle_lead

#: Samples per internal chunk of :meth:`SpeedEstimator.update` (fits in L2 cache).
CHUNK = 65536
#: Groups of at most this many samples take the per-sample path in plain
#: floats (:meth:`SpeedEstimator._update_small`): the same arithmetic, sample
#: by sample, without the fixed cost of some hundred numpy calls a group.
SMALL = 24
#: With the compiled kernel, groups from this size on take it (a single sample
#: costs the same on both; from a few samples on the kernel wins).
KERNEL_MIN = 2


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
    variance : float
        Running variance of the instantaneous solution psi/phi around
        omega_hat [(rad/s)^2], exponentially weighted over excited samples
        with time constant ``variance_tau``, after the batch.
    accepted : ndarray (n,) of bool
        Sample passed the input checks.
    excited : ndarray (n,) of bool
        Sample accepted and above the method's excitation floor.
    n_nonfinite, n_bad_stamp : int
        Rejections by cause.
    n_excited : int
        Accepted samples above the excitation floor.
    variance_series : ndarray (n,) or None
        The running variance after each sample, when the estimator's
        ``track_variance`` is set (offline tools); None otherwise.
    angle : ndarray (n,) or None
        The rotor's electrical angle after each sample [rad], for the methods that have
        one (``methods.METHODS[m].has_angle``; NaN before the method has one); None for
        the others.
    """

    t: np.ndarray
    omega_hat: np.ndarray
    psi: np.ndarray
    phi: np.ndarray
    residual: np.ndarray
    variance: float
    accepted: np.ndarray
    excited: np.ndarray
    n_nonfinite: int
    n_bad_stamp: int
    n_excited: int
    variance_series: np.ndarray | None = None
    angle: np.ndarray | None = None

    @property
    def n_in(self) -> int:
        return int(self.t.shape[0])

    @property
    def n_accepted(self) -> int:
        return self.n_in - self.n_rejected

    @property
    def n_rejected(self) -> int:
        return self.n_nonfinite + self.n_bad_stamp

    @property
    def n_unexcited(self) -> int:
        return self.n_accepted - self.n_excited


@dataclass
class Counters:
    """Cumulative input counters of an estimator since construction."""

    samples_in: int = 0
    accepted: int = 0
    nonfinite: int = 0
    bad_stamp: int = 0
    unexcited: int = 0
    resets: int = 0

    def add(self, n: int, nonfinite: int, bad_stamp: int, excited: int) -> None:
        """Count a group of n samples by what became of them."""
        accepted = n - nonfinite - bad_stamp
        self.samples_in += n
        self.accepted += accepted
        self.nonfinite += nonfinite
        self.bad_stamp += bad_stamp
        self.unexcited += accepted - excited


class SpeedEstimator(ABC):
    """Base class: subclasses provide the regression and its normalisation.

    Parameters
    ----------
    motor : MotorParams
        Motor parameters (each method uses only those it needs).
    params : EstimatorParams
        Gain, initial value, excitation threshold, variance time constant.
    """

    #: Name of the method (the ``estimator.method`` parameter; its declaration, what it
    #: needs and how it runs, is ``sensorless_speed.methods.METHODS[method]``).
    method: str = ""
    #: Also return the variance after every sample (EstimateBatch.variance_series).
    track_variance: bool = False
    #: Take the per-sample float path for groups of at most SMALL samples
    #: (False forces the array path, as the equality tests do).
    small_path: bool = True
    #: Run groups through the compiled kernel (:mod:`sensorless_speed.kernels`)
    #: when numba is there (False forces the numpy and float paths).
    kernel: bool = True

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
        self.last_dt = 0.0  # the step before last_t [s] (0: none yet)
        self._reset_regression()

    def diagnostics(self) -> dict[str, float]:
        """Method-specific values for the diagnostics (none by default)."""
        return {}

    def rotor_angle(self) -> float | None:
        """The rotor's electrical angle at the newest sample [rad], where the method has one."""
        return None

    @property
    def has_angle(self) -> bool:
        """The method gives the rotor's angle (EstimateBatch.angle per sample)."""
        return METHODS[self.method].has_angle

    def _reported_angle(self, theta: float) -> float:
        """An observer's angle [rad electrical] less omega_e times the part of the
        recorded voltage's delay its step does not place (``tracking.angle_lead``)."""
        lead = angle_lead(self.params.voltage_delay, self.last_dt)
        return theta - self.motor.n_p * lead * self.omega_hat

    def _angle_now(self) -> float:
        a = self.rotor_angle()
        return math.nan if a is None else a

    def set_motor(self, motor: MotorParams) -> None:
        """Hand the estimator another model of the same motor (an online identification's):
        the estimate and the state are kept, the next samples use it. The number of pole
        pairs cannot change (the state is in electrical radians), and a model-based method
        keeps a magnet (ParameterError otherwise)."""
        if motor.n_p != self.motor.n_p:
            raise ParameterError(
                f"motor.n_p cannot change on the fly ({self.motor.n_p} -> {motor.n_p})"
            )
        if METHODS[self.method].model_based and not motor.lambda_m > 0.0:
            raise ParameterError(f"estimator.method {self.method} needs motor.lambda_m > 0")
        self.motor = motor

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
        self,
        t: np.ndarray,
        dt: np.ndarray,
        i1: np.ndarray,
        i2: np.ndarray,
        v1: np.ndarray,
        v2: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """psi, phi and the excitation mask for accepted samples.

        dt[0] = 0 when there was no earlier sample.
        """

    def _normalisation(self, phi: np.ndarray) -> np.ndarray | float:
        """n(phi) of the gradient law; 1 is the paper's plain gradient (34)."""
        return 1.0

    @abstractmethod
    def _regress_step(
        self, t: float, dt: float, i1: float, i2: float, v1: float, v2: float
    ) -> tuple[float, float, bool]:
        """psi, phi and the excitation of one accepted sample: :meth:`_regress` in floats."""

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
        if n and self.kernel and _kernels.enabled() and (n >= KERNEL_MIN or not self.small_path):
            return self._update_kernel(t, i_ab, v_ab)
        if 0 < n <= SMALL and self.small_path:
            return self._update_small(t, i_ab, v_ab)
        if n <= CHUNK:
            return self._update_chunk(t, i_ab, v_ab)
        # Long records go through in cache-sized chunks (about twice as fast
        # as whole-array passes through main memory); same code, same result.
        parts = [
            self._update_chunk(t[a : a + CHUNK], i_ab[a : a + CHUNK], v_ab[a : a + CHUNK])
            for a in range(0, n, CHUNK)
        ]
        return EstimateBatch(
            t=t,
            omega_hat=np.concatenate([p.omega_hat for p in parts]),
            psi=np.concatenate([p.psi for p in parts]),
            phi=np.concatenate([p.phi for p in parts]),
            residual=np.concatenate([p.residual for p in parts]),
            variance=self.variance,
            accepted=np.concatenate([p.accepted for p in parts]),
            excited=np.concatenate([p.excited for p in parts]),
            n_nonfinite=sum(p.n_nonfinite for p in parts),
            n_bad_stamp=sum(p.n_bad_stamp for p in parts),
            n_excited=sum(p.n_excited for p in parts),
            variance_series=(
                np.concatenate([p.variance_series for p in parts]) if self.track_variance else None
            ),
            angle=np.concatenate([p.angle for p in parts]) if self.has_angle else None,
        )

    def _update_chunk(self, t: np.ndarray, i_ab: np.ndarray, v_ab: np.ndarray) -> EstimateBatch:
        n = t.shape[0]
        # Column views (strided): the chunk is in cache, a copy would cost more.
        cols = [i_ab[:, 0], i_ab[:, 1], v_ab[:, 0], v_ab[:, 1]]
        # Any NaN or inf makes the sum non-finite; only then look sample by sample.
        with np.errstate(all="ignore"):
            all_finite = n == 0 or (
                bool(np.isfinite(t.sum()))
                and float(np.abs(i_ab).max()) < MAX_INPUT
                and float(np.abs(v_ab).max()) < MAX_INPUT
            )
        if all_finite:
            finite = np.ones(n, dtype=bool)
            n_finite = n
        else:
            finite = np.isfinite(t)
            for x in cols:
                finite &= np.abs(x) < MAX_INPUT  # False for NaN too
            n_finite = int(np.count_nonzero(finite))
        last_t = -np.inf if self.last_t is None else self.last_t
        if n_finite == n and (n == 0 or t[0] > last_t) and bool(np.all(t[1:] > t[:-1])):
            accepted = finite  # the common case: every sample in order
            n_acc = n
        else:
            # A stamp must exceed every earlier finite stamp (equal, by
            # induction, to the latest accepted one); see the module docstring.
            prev_max = np.empty(n)
            prev_max[0] = last_t
            np.maximum.accumulate(
                np.maximum(np.where(finite, t, -np.inf)[:-1], last_t), out=prev_max[1:]
            )
            accepted = finite & (t > prev_max)
            n_acc = int(np.count_nonzero(accepted))
            t = t.copy()
            t_acc = t[accepted]
            cols = [x[accepted] for x in cols]
        ta = t if n_acc == n else t_acc
        dt = np.empty(n_acc)
        if n_acc:
            with np.errstate(over="ignore"):  # extreme stamps: inf steps, clipped later
                dt[0] = 0.0 if self.last_t is None else ta[0] - self.last_t
                np.subtract(ta[1:], ta[:-1], out=dt[1:])
        var_before = self.variance
        psi_a, phi_a, floor_a = self._regress(ta, dt, *cols)
        omega_a, excited_a = self._gradient_law(dt, psi_a, phi_a, floor_a)
        var_series = None
        if self.track_variance:
            var_a = self._variance_series(dt, psi_a, phi_a, omega_a, excited_a, var_before)
            if n_acc == n:
                var_series = var_a
            else:
                var_series = np.full(n, var_before)

        if n_acc == n:
            omega_hat, psi, phi, excited = omega_a, psi_a, phi_a, excited_a
        else:  # back to the input's length, holding the estimate over rejections
            idx = np.flatnonzero(accepted)
            held = np.maximum.accumulate(np.where(accepted, np.arange(n), -1))
            pos = np.cumsum(accepted) - 1  # position in the accepted arrays
            omega_hat = np.full(n, self.omega_hat)
            has = held >= 0
            omega_hat[has] = omega_a[pos[held[has]]]
            psi = np.zeros(n)
            phi = np.zeros(n)
            psi[idx] = psi_a
            phi[idx] = phi_a
            excited = np.zeros(n, dtype=bool)
            excited[idx] = excited_a
            if var_series is not None:
                var_series[has] = var_a[pos[held[has]]]

        if n_acc:
            self.omega_hat = float(omega_a[-1])
            self.last_t = float(ta[-1])
        n_exc = int(np.count_nonzero(excited_a))
        return self._batch(
            t,
            omega_hat,
            psi,
            phi,
            accepted,
            excited,
            var_series,
            n - n_finite,
            n_finite - n_acc,
            n_exc,
        )

    # -- compiled kernel ------------------------------------------------------
    def _pack(self, st: np.ndarray) -> None:
        """Write the method's state into the kernel's state vector (subclasses extend)."""
        st[_kernels.OMEGA] = self.omega_hat
        st[_kernels.VAR] = self.variance
        st[_kernels.LAST_T] = math.nan if self.last_t is None else self.last_t
        st[_kernels.LAST_DT] = self.last_dt

    def _unpack(self, st: np.ndarray) -> None:
        """Read the state back after the kernel ran (subclasses extend)."""
        self.omega_hat = float(st[_kernels.OMEGA])
        self.variance = float(st[_kernels.VAR])
        last = float(st[_kernels.LAST_T])
        self.last_t = None if math.isnan(last) else last
        self.last_dt = float(st[_kernels.LAST_DT])

    def _update_kernel(self, t: np.ndarray, i_ab: np.ndarray, v_ab: np.ndarray) -> EstimateBatch:
        """:meth:`_update_small` compiled: the same per-sample steps, for any group size."""
        st = np.zeros(_kernels.STATE)
        self._pack(st)
        key = (self.motor, self.params, self.method)
        if getattr(self, "_kparams_key", None) != key:
            self._kparams = _kernels.params_vector(self.motor, self.params, self.method)
            self._kparams_key = key
        om, ps, ph, acc, exc, var, ang, n_nf, n_bad, n_exc = _kernels.run(
            t, i_ab, v_ab, st, self._kparams
        )
        self._unpack(st)
        return self._batch(t, om, ps, ph, acc, exc, var, n_nf, n_bad, n_exc, ang)

    def _batch(self, t, om, ps, ph, acc, exc, var, n_nf, n_bad, n_exc, angle=None) -> EstimateBatch:
        """The EstimateBatch of a group (every path); the counters updated."""
        self.counters.add(t.shape[0], n_nf, n_bad, n_exc)
        return EstimateBatch(
            t=t,
            omega_hat=om,
            psi=ps,
            phi=ph,
            residual=ps - om * ph,
            variance=self.variance,
            accepted=acc,
            excited=exc,
            n_nonfinite=n_nf,
            n_bad_stamp=n_bad,
            n_excited=n_exc,
            variance_series=var if self.track_variance else None,
            angle=angle if self.has_angle else None,
        )

    def _update_small(self, t: np.ndarray, i_ab: np.ndarray, v_ab: np.ndarray) -> EstimateBatch:
        """:meth:`_update_chunk` for a few samples, one after the other in plain floats.

        The same input policy, regression, law and variance as the array path,
        evaluated sample by sample (the array path's recurrences are the same
        sums in another order: equal to rounding, tested to 1e-12).
        """
        n = t.shape[0]
        tl, il, vl = t.tolist(), i_ab.tolist(), v_ab.tolist()
        omega = [0.0] * n
        psi = [0.0] * n
        phi = [0.0] * n
        accepted = [False] * n
        excited = [False] * n
        var_series = [0.0] * n
        track_angle = self.has_angle
        angle = [math.nan] * n if track_angle else None
        ang = self._angle_now() if track_angle else math.nan
        n_nonfinite = n_bad = n_exc = 0
        tau = self.params.variance_tau
        for k in range(n):
            tk = tl[k]
            (a, b), (c, d) = il[k], vl[k]
            last = self.last_t
            if not (
                math.isfinite(tk)
                and abs(a) < MAX_INPUT
                and abs(b) < MAX_INPUT
                and abs(c) < MAX_INPUT
                and abs(d) < MAX_INPUT
            ):
                n_nonfinite += 1
            elif last is not None and not tk > last:
                n_bad += 1
            else:
                dt = 0.0 if last is None else tk - last
                if dt > 0.0:
                    self.last_dt = dt
                ps, ph, floor = self._regress_step(tk, dt, a, b, c, d)
                h = min(dt, MAX_STEP)
                w, exc, target = self._law_step(h, ps, ph, floor)
                if exc:
                    x = h / tau
                    e = target - w
                    self.variance = self.variance * math.exp(-x) - math.expm1(-x) * (e * e)
                    n_exc += 1
                self.omega_hat = w
                self.last_t = tk
                psi[k], phi[k], accepted[k], excited[k] = ps, ph, True, exc
                if track_angle:
                    ang = self._angle_now()
            omega[k] = self.omega_hat
            var_series[k] = self.variance
            if track_angle:
                angle[k] = ang
        return self._batch(
            t,
            np.array(omega),
            np.array(psi),
            np.array(phi),
            np.array(accepted, dtype=bool),
            np.array(excited, dtype=bool),
            np.array(var_series) if self.track_variance else None,
            n_nonfinite,
            n_bad,
            n_exc,
            np.array(angle) if track_angle else None,
        )

    def _law_step(
        self, dt: float, psi: float, phi: float, floor: bool
    ) -> tuple[float, bool, float]:
        """One sample of :meth:`_gradient_law_unchecked`: omega_hat, excited, psi/phi."""
        if not floor or phi == 0.0:
            return self._law_scalar(dt, 0.0, 0.0, False, phi), False, 0.0
        target = psi / phi
        try:
            g = self.params.law_gain(self.method) * self._normalisation(phi) * (phi * phi)
        except OverflowError:
            g = math.inf
        if not (abs(target) < MAX_SPEED and math.isfinite(g)):
            return self._law_scalar(dt, 0.0, 0.0, False, phi), False, 0.0
        return self._law_scalar(dt, target, g, True, phi), True, target

    def _law_scalar(self, dt: float, target: float, g: float, excited: bool, phi: float) -> float:
        """omega_hat after one sample: :meth:`_law` in floats."""
        one_minus_decay = -math.expm1(-(g * dt))
        return (1.0 - one_minus_decay) * self.omega_hat + one_minus_decay * target

    def _variance_series(self, dt, psi, phi, omega, excited, var0) -> np.ndarray:
        """The running variance after each accepted sample (the recurrence form of
        the final value computed in the gradient law)."""
        with np.errstate(all="ignore"):
            x = np.where(excited, np.minimum(dt, MAX_STEP) / self.params.variance_tau, 0.0)
            e = np.where(excited, psi / np.where(excited, phi, 1.0) - omega, 0.0)
            return linear_recurrence(np.exp(-x), -np.expm1(-x) * e * e, var0)

    def _law(
        self,
        dt: np.ndarray,
        target: np.ndarray,
        g: np.ndarray,
        excited: np.ndarray,
        phi: np.ndarray,
    ) -> np.ndarray:
        """omega_hat after each sample: the exact-step gradient law (module docstring).

        ``target`` = psi/phi and ``g`` = k n(phi) phi^2 are 0 where not excited.
        """
        g = g * dt
        one_minus_decay = -np.expm1(-g)
        return linear_recurrence(1.0 - one_minus_decay, one_minus_decay * target, self.omega_hat)

    def _gradient_law(
        self, dt: np.ndarray, psi: np.ndarray, phi: np.ndarray, floor: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Input masks, the law of the method and the variance state, for accepted samples."""
        p = self.params
        with np.errstate(all="ignore"):
            return self._gradient_law_unchecked(np.minimum(dt, MAX_STEP), psi, phi, floor, p)

    def _gradient_law_unchecked(self, dt, psi, phi, floor, p) -> tuple[np.ndarray, np.ndarray]:
        target = psi / phi
        g = p.law_gain(self.method) * self._normalisation(phi) * (phi * phi)
        n = phi.shape[0]
        # Reductions first: in the common case every sample is excited and sane.
        if n and (
            bool(floor.all()) and float(np.abs(target).max()) < MAX_SPEED and np.isfinite(g.sum())
        ):
            excited = np.ones(n, dtype=bool)
        else:
            excited = floor & (phi != 0)
            excited &= np.abs(target) < MAX_SPEED  # False for NaN and inf too
            excited &= np.isfinite(g)
            target = np.where(excited, target, 0.0)
            g = np.where(excited, g, 0.0)
        omega = self._law(dt, target, g, excited, phi)
        # Running variance of target around omega_hat, exponentially weighted
        # over excited samples with time constant variance_tau; only its final
        # value is kept. Weight of sample j: (1 - exp(-dt_j/tau)) exp(-(time
        # after j)/tau), never overflowing.
        if excited.any():
            x = dt / p.variance_tau
            if not excited.all():
                x = np.where(excited, x, 0.0)
            after = np.cumsum(x[::-1])[::-1]  # time from j-1 to the end, j included
            total = float(after[0])
            after -= x  # time after sample j
            np.negative(after, out=after)
            np.exp(after, out=after)
            after *= -np.expm1(-x)
            e = target - omega
            e *= e
            if not excited.all():
                e[~excited] = 0.0
            self.variance = float(self.variance * np.exp(-total) + np.dot(after, e))
        return omega, excited
