"""Measurement noise of the paper's third experiment.

delta(t) = W(s) w(t) with W(s) = 0.005 / (0.00004 s^2 + 0.0006 s + 1) and w
band-limited white noise of power N. As in Simulink's Band-Limited White
Noise block, w is held over each sample period Ts with variance N / Ts, so the
zero-order-hold discretisation of W(s) is exact for it.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

#: Numerator and denominator of W(s), highest power first.
W_NUM = (0.005,)
W_DEN = (0.00004, 0.0006, 1.0)


class ShapedNoise:
    """Streaming generator of W(s)-shaped noise, one independent channel per column.

    Parameters
    ----------
    power : float
        Noise power N of the white input (Simulink convention).
    sample_time : float
        Sample period Ts [s]; the white input has variance N / Ts.
    channels : int
        Number of independent channels (2 for alpha-beta currents).
    seed : int
        Seed of the random generator; the same seed gives the same stream.
    """

    def __init__(self, power: float, sample_time: float, channels: int = 2, seed: int = 0):
        if power < 0 or sample_time <= 0:
            raise ValueError("noise power must be >= 0 and sample_time > 0")
        self.power = power
        self.sample_time = sample_time
        self.channels = channels
        self._rng = np.random.default_rng(seed)
        num, den, _ = signal.cont2discrete((W_NUM, W_DEN), sample_time, method="zoh")
        self._b = np.ravel(num)
        self._a = np.ravel(den)
        self._zi = np.zeros((max(len(self._a), len(self._b)) - 1, channels))
        self._std = np.sqrt(power / sample_time)

    def draw(self, n: int) -> np.ndarray:
        """The next ``n`` noise samples, shape (n, channels)."""
        if self.power == 0:
            return np.zeros((n, self.channels))
        w = self._std * self._rng.standard_normal((n, self.channels))
        y, self._zi = signal.lfilter(self._b, self._a, w, axis=0, zi=self._zi)
        return y
