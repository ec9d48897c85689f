"""A virtual encoder: the rotor's speed and, where a method has one, its angle.

A method that tracks the rotor flux (``flux_pll``) knows the electrical angle
theta_e of the rotor's d axis, modulo 2 pi. A robot stack that uses an encoder
wants a mechanical position that does not wrap every electrical turn:
:class:`VirtualEncoder` accumulates the wrapped increments of theta_e into a
continuous angle and divides by n_p. The turns between two estimates come
from the speed (estimates may be a whole batch apart), the rest from the angle:

    d_k = n_p (omega_k + omega_{k-1}) / 2 (t_k - t_{k-1})
    position_k = position_{k-1} + (d_k + wrap(theta_e,k - theta_e,k-1 - d_k)) / n_p,

starting at theta_e,0 / n_p. Without a position sensor no method can tell the
n_p pole pairs apart, so the position is the rotor angle up to a whole number of
pole pitches (2 pi / n_p) fixed at the start; speed and relative motion are
exact as long as the PLL stays locked and the speed is right to within half an
electrical turn over the time between two estimates.

The angle error against a true position compares electrical angles,
wrap(n_p (position_hat - position_true)) / n_p [rad, mechanical], which the
pole-pitch ambiguity cannot affect.
"""

from __future__ import annotations

import math

TWO_PI = 2.0 * math.pi


def wrap(x: float) -> float:
    """x mapped into [-pi, pi)."""
    return (x + math.pi) % TWO_PI - math.pi


class VirtualEncoder:
    """Continuous mechanical angle from a wrapped electrical one; angle errors against truth.

    Parameters
    ----------
    n_p : int
        Pole pairs.
    """

    def __init__(self, n_p: int):
        self.n_p = int(n_p)
        self.reset()

    def reset(self) -> None:
        """Forget the angle (after an estimator reset)."""
        self.position: float | None = None
        self._theta_e: float | None = None
        self._ns: int | None = None
        self._omega = 0.0
        self._err2 = 0.0
        self._err_n = 0

    def update(self, ns: int, theta_e: float | None, omega_hat: float) -> float | None:
        """The estimate at stamp ns [ns]; returns the position [rad, mechanical] or None.

        ``theta_e`` is the method's electrical angle (None for a method without
        one), ``omega_hat`` the mechanical speed [rad/s].
        """
        if theta_e is None or not math.isfinite(theta_e):
            return None
        if self._theta_e is None or self.position is None or self._ns is None:
            self.position = theta_e / self.n_p
        else:
            d = self.n_p * 0.5 * (omega_hat + self._omega) * (ns - self._ns) * 1e-9
            self.position += (d + wrap(theta_e - self._theta_e - d)) / self.n_p
        self._theta_e, self._ns, self._omega = theta_e, ns, omega_hat
        return self.position

    def add_truth(self, ns: int, position: float, max_gap_ns: int = 10_000_000) -> float | None:
        """A true mechanical angle at stamp ns: its error [rad, mechanical], or None.

        The estimate is carried to the truth's stamp at its own speed when they
        differ by at most ``max_gap_ns``; a truth further away is not compared.
        """
        if self.position is None or self._ns is None or not math.isfinite(position):
            return None
        gap = ns - self._ns
        if abs(gap) > max_gap_ns:
            return None
        at = self.position + self._omega * gap * 1e-9
        e = wrap(self.n_p * (at - position)) / self.n_p
        self._err2 += e * e
        self._err_n += 1
        return e

    def error_rms(self) -> float | None:
        """RMS of the angle errors since start [rad, mechanical], None without truth."""
        return math.sqrt(self._err2 / self._err_n) if self._err_n else None
