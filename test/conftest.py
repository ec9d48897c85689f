"""Shared fixtures: simulated records (cached per session) and synthetic signals."""

from __future__ import annotations

import os

import numpy as np
import pytest

# DDS stays on loopback in every test process (the Makefile sets it too).
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("MPLBACKEND", "Agg")

from sensorless_speed.params import DriveParams, MotorParams
from sensorless_speed.scenarios import constant, paper_step
from sensorless_speed.simulate import simulate


@pytest.fixture(scope="session")
def motor() -> MotorParams:
    return MotorParams()


@pytest.fixture(scope="session")
def steady_60(motor):
    """10 s at xi0 = 60 rad/s, A0 = 60 V, 1 kHz: the first segment of paper_step."""
    return simulate(constant(xi0=60.0, duration=10.0), motor, DriveParams(), sample_rate=1000.0)


@pytest.fixture(scope="session")
def short_step(motor):
    """paper_step compressed: the frequency step at 4 s, 16 s in all."""
    sc = paper_step(step_time=4.0, duration=16.0)
    return sc, simulate(sc, motor, DriveParams(), sample_rate=1000.0)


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
