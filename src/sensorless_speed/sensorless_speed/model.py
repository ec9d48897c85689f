"""PMSM model in the stator (alpha-beta) frame, equations (4)-(6) of the paper.

    L di/dt   = -R i - lambda_m omega C'(theta) + v                     (4)
    j domega  = -f omega + lambda_m i^T C'(theta) - tau_l               (5)
    dtheta/dt = omega                                                   (6)
    C'(theta) = n_p [-sin(n_p theta), cos(n_p theta)]^T                 (7)

omega and theta are mechanical; the electrical angle is n_p theta.
"""

from __future__ import annotations

import math

import numpy as np

from .params import MotorParams

#: Names of the motor's state variables, in state-vector order.
MOTOR_STATE = ("i1", "i2", "omega", "theta")


def motor_derivatives(
    i1: float,
    i2: float,
    omega: float,
    theta: float,
    v1: float,
    v2: float,
    tau_l: float,
    motor: MotorParams,
) -> tuple[float, float, float, float]:
    """Right-hand side of (4)-(6) for plain floats; returns d/dt (i1, i2, omega, theta)."""
    n_p = motor.n_p
    s = math.sin(n_p * theta)
    c = math.cos(n_p * theta)
    e = motor.lambda_m * omega * n_p  # back-EMF amplitude
    di1 = (-motor.R * i1 + e * s + v1) / motor.L
    di2 = (-motor.R * i2 - e * c + v2) / motor.L
    tau_e = motor.lambda_m * n_p * (i2 * c - i1 * s)
    domega = (-motor.f * omega + tau_e - tau_l) / motor.j
    return di1, di2, domega, omega


def electrical_torque(i_ab: np.ndarray, theta: np.ndarray, motor: MotorParams) -> np.ndarray:
    """tau_e = lambda_m i^T C'(theta) [N m] for arrays i_ab (n, 2) and theta (n,)."""
    ang = motor.n_p * np.asarray(theta)
    i_ab = np.asarray(i_ab)
    return motor.lambda_m * motor.n_p * (i_ab[:, 1] * np.cos(ang) - i_ab[:, 0] * np.sin(ang))


def power_balance(
    t: np.ndarray,
    i_ab: np.ndarray,
    v_ab: np.ndarray,
    omega: np.ndarray,
    theta: np.ndarray,
    motor: MotorParams,
    tau_l: np.ndarray | float | None = None,
) -> dict[str, float]:
    """Energy terms of (4)-(5) over a record, by the trapezoidal rule [J].

    From (4): i^T v = R |i|^2 + d/dt(L |i|^2 / 2) + omega tau_e, and from (5):
    omega tau_e = d/dt(j omega^2 / 2) + f omega^2 + tau_l omega.
    Returns the input energy and each term; ``residual`` is input minus their sum.
    """
    t = np.asarray(t, dtype=float)
    i_ab = np.asarray(i_ab, dtype=float)
    v_ab = np.asarray(v_ab, dtype=float)
    omega = np.asarray(omega, dtype=float)
    tau = motor.tau_l if tau_l is None else tau_l
    i2 = np.sum(i_ab**2, axis=1)
    e_in = np.trapezoid(np.sum(i_ab * v_ab, axis=1), t)
    e_cu = np.trapezoid(motor.R * i2, t)
    e_mag = 0.5 * motor.L * (i2[-1] - i2[0])
    e_kin = 0.5 * motor.j * (omega[-1] ** 2 - omega[0] ** 2)
    e_fric = np.trapezoid(motor.f * omega**2, t)
    e_load = np.trapezoid(np.broadcast_to(tau, omega.shape) * omega, t)
    total = e_cu + e_mag + e_kin + e_fric + e_load
    return {
        "input": float(e_in),
        "copper": float(e_cu),
        "magnetic": float(e_mag),
        "kinetic": float(e_kin),
        "friction": float(e_fric),
        "load": float(e_load),
        "residual": float(e_in - total),
    }
