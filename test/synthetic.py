"""Synthetic signals that satisfy the paper's assumption exactly."""

from __future__ import annotations

import numpy as np
from sensorless_speed.params import MotorParams


def aligned_signals(
    motor: MotorParams, omega: float, a_i: float, t: np.ndarray, theta0: float = 0.3
) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state current and voltage of (4) with v along the back-EMF.

    i = a_i [cos(th + g), sin(th + g)], th = n_p (omega t + theta0), and
    g = pi/2 - atan2(omega_e L, R) rotates R i + L di/dt onto the q axis, so
    that v = R i + L di/dt + lambda_m omega C'(theta) is parallel to C'(theta):
    the assumption under which the paper's step (30) is exact.
    """
    w_e = motor.n_p * omega
    th = motor.n_p * (omega * t + theta0)
    g = np.pi / 2 - np.arctan2(w_e * motor.L, motor.R)
    i = a_i * np.column_stack((np.cos(th + g), np.sin(th + g)))
    di = w_e * np.column_stack((-i[:, 1], i[:, 0]))
    emf = motor.lambda_m * omega * motor.n_p * np.column_stack((-np.sin(th), np.cos(th)))
    v = motor.R * i + motor.L * di + emf
    return i, v
