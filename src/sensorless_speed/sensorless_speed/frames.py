"""Reference frames: phase (a, b, c), stator (alpha, beta) and rotor (d, q).

Amplitude-invariant Clarke transform (a balanced set of phase values with peak
X gives an alpha-beta vector of length X)::

    alpha = (2 a - b - c) / 3,   beta = (b - c) / sqrt(3),   zero = (a + b + c) / 3

and its inverse a = alpha + zero, b = -alpha/2 + sqrt(3)/2 beta + zero,
c = -alpha/2 - sqrt(3)/2 beta + zero. The Park rotation by the electrical angle
theta_e gives d = alpha cos + beta sin, q = -alpha sin + beta cos.
"""

from __future__ import annotations

import numpy as np

SQRT3 = float(np.sqrt(3.0))


def clarke(
    a: np.ndarray | float, b: np.ndarray | float, c: np.ndarray | float
) -> tuple[np.ndarray | float, np.ndarray | float, np.ndarray | float]:
    """(alpha, beta, zero-sequence) of phase values, amplitude-invariant."""
    return (2.0 * a - b - c) / 3.0, (b - c) / SQRT3, (a + b + c) / 3.0


def inverse_clarke(
    alpha: np.ndarray | float, beta: np.ndarray | float, zero: np.ndarray | float = 0.0
) -> tuple[np.ndarray | float, np.ndarray | float, np.ndarray | float]:
    """Phase values (a, b, c) of an alpha-beta vector plus a zero-sequence part."""
    half_b = 0.5 * SQRT3 * beta
    return alpha + zero, -0.5 * alpha + half_b + zero, -0.5 * alpha - half_b + zero


def to_dq(x_ab: np.ndarray, theta_e: np.ndarray) -> np.ndarray:
    """Rotor-frame components (n, 2) of stator-frame vectors x_ab (n, 2) at angles theta_e."""
    c = np.cos(theta_e)
    s = np.sin(theta_e)
    x_ab = np.asarray(x_ab)
    return np.column_stack((c * x_ab[:, 0] + s * x_ab[:, 1], -s * x_ab[:, 0] + c * x_ab[:, 1]))
