"""Excitation with physical meaning: a signal's amplitude against its own noise floor.

Whether a sample carries information about the speed depends on how far the
measured vector stands out of its noise, not on an absolute number in the
regressor's units. Each signal (current, voltage) gets a running estimate of
its noise power from its second differences,

    d2[k] = x[k] - 2 x[k-1] + x[k-2],   E|d2|^2 = 6 P   for white noise of power P = E|n|^2,

while a smooth signal contributes only (omega_e dt)^2 |x| (its curvature,
counted as noise: conservative, and 1e-5 of |x|^2 at 60 rad/s and 1 kHz).
The running estimate is a geometric mean, an exponentially weighted mean of
ln(|d2|^2 / 6) with time constant ``noise_tau``, corrected by e^gamma (gamma
Euler's constant: for the exponential distribution of |d2|^2 the geometric
mean is e^-gamma times the mean). In the log domain the recurrence stays
linear (one :func:`~sensorless_speed.recurrence.linear_recurrence`), and a
burst of large differences at a step moves the estimate by a bounded factor
instead of inflating it by the burst's power. The noise RMS never goes below
an absolute resolution floor (``min_current`` [A], ``min_voltage`` [V]).

A signal is excited when its amplitude exceeds ``min_snr`` times its noise RMS
(after the estimator's filter, for filtered signals); its weight in a fusion
of rates is its SNR |x|^2 / N, the inverse variance of the angle it yields.
"""

from __future__ import annotations

import numpy as np

from . import tracking
from .recurrence import linear_recurrence

#: e^gamma: mean / geometric mean of an exponentially distributed variable.
EXP_GAMMA = tracking.EXP_GAMMA


#: Second differences averaged before a noise estimate counts (its log has a
#: standard deviation of sqrt(pi^2 / 6 / 32) = 0.23 then).
WARM_UP = tracking.WARM_UP


class NoiseFloor:
    """Streaming noise-power estimate of one complex (alpha + j beta) signal.

    The running mean is bias-corrected (the weights are normalised by their
    own sum, as in an EWMA started from nothing), and the estimate counts only
    after WARM_UP second differences: before that it is inf (nothing excited).

    Parameters
    ----------
    tau : float
        Time constant of the running geometric mean [s].
    floor : float
        Smallest noise RMS [signal units]: the resolution of any real chain.
    """

    def __init__(self, tau: float, floor: float):
        self.tau = tau
        self.floor2 = floor * floor
        self.reset()

    def reset(self) -> None:
        self._x1: complex | None = None  # x[k-1]
        self._x2: complex | None = None  # x[k-2]
        self._acc = 0j  # sum of weighted ln(e) + j sum of weights
        self._count = 0

    def update(self, dt: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Noise power E|n|^2 after each sample of ``x`` (n,) complex.

        ``dt`` are the steps [s] (dt[0] the step from the previous call's last
        sample); inf until WARM_UP second differences have been seen.
        """
        n = x.shape[0]
        if n == 0:
            return np.zeros(0)
        prev = [v for v in (self._x2, self._x1) if v is not None]
        full = np.concatenate((np.asarray(prev, dtype=complex), x)) if prev else x
        m = full.shape[0] - 2  # second differences available
        out = np.full(n, np.inf)
        if m > 0:
            d2 = full[2:] - 2.0 * full[1:-1] + full[:-2]
            e = d2.real * d2.real + d2.imag * d2.imag
            e *= 1.0 / 6.0
            np.maximum(e, self.floor2, out=e)
            w = 1.0 - np.exp(-np.maximum(dt[n - m :], 0.0) / self.tau)
            acc = linear_recurrence(1.0 - w, w * (np.log(e) + 1j), self._acc)
            self._acc = complex(acc[-1])
            with np.errstate(all="ignore"):
                est = np.exp(acc.real / acc.imag) * EXP_GAMMA
            np.maximum(est, self.floor2, out=est)
            counts = self._count + np.arange(1, m + 1)
            est[counts < WARM_UP] = np.inf
            self._count = int(min(counts[-1], WARM_UP))
            out[n - m :] = est
        if n >= 2:
            self._x2, self._x1 = complex(x[-2]), complex(x[-1])
        else:
            self._x2, self._x1 = self._x1, complex(x[-1])
        return out

    def pack(self, st, o: int) -> None:
        """The state into 8 slots of a kernel state vector from ``o`` (:mod:`.kernels`)."""
        stored = 0 if self._x1 is None else (1 if self._x2 is None else 2)
        x1 = self._x1 or 0j
        x2 = self._x2 or 0j
        st[o : o + 8] = (x1.real, x1.imag, x2.real, x2.imag, stored, *_ri(self._acc), self._count)

    def unpack(self, st, o: int) -> None:
        """The state back from the slots :meth:`pack` wrote."""
        stored = int(st[o + 4])
        self._x1 = complex(float(st[o]), float(st[o + 1])) if stored >= 1 else None
        self._x2 = complex(float(st[o + 2]), float(st[o + 3])) if stored >= 2 else None
        self._acc = complex(float(st[o + 5]), float(st[o + 6]))
        self._count = int(st[o + 7])

    def step(self, dt: float, x: complex) -> float:
        """:meth:`update` for one sample, in plain floats (IEEE results, no exceptions):
        :func:`sensorless_speed.tracking.noise_step`, the step the kernel compiles."""
        stored = 0 if self._x1 is None else (1 if self._x2 is None else 2)
        x1 = self._x1 or 0j
        x2 = self._x2 or 0j
        state = (x1.real, x1.imag, x2.real, x2.imag, stored, *_ri(self._acc), self._count)
        est, st = tracking.noise_step(state, dt, x.real, x.imag, self.tau, self.floor2)
        stored = int(st[4])
        self._x1 = complex(st[0], st[1])
        self._x2 = complex(st[2], st[3]) if stored >= 2 else None
        self._acc = complex(st[5], st[6])
        self._count = int(st[7])
        return est


def _ri(z: complex) -> tuple[float, float]:
    return z.real, z.imag
