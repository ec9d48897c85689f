"""PMSM model in the stator (alpha-beta) frame, equations (4)-(6) of the paper.

    L di/dt   = -R i - lambda_m omega C'(theta) + v                     (4)
    j domega  = -f omega + lambda_m i^T C'(theta) - tau_l               (5)
    dtheta/dt = omega                                                   (6)
    C'(theta) = n_p [-sin(n_p theta), cos(n_p theta)]^T                 (7)

omega and theta are mechanical; the electrical angle is n_p theta.

A salient motor (L_d != L_q) follows the rotor-frame equations of
:class:`~sensorless_speed.params.MotorParams`; its stator current i = R(theta_e)
i_dq then obeys di/dt = R(theta_e) di_dq/dt + omega_e R(theta_e + pi/2) i_dq,
which for L_d = L_q reduces to (4). The torque factor K (``motor.scaling``)
multiplies the torque and the electrical power (K = 1 is the paper's model).
"""

from __future__ import annotations

import math

import numpy as np

from .params import MotorParams
from .saturation import q_energy, q_flux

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
    if motor.salient:
        return _salient_derivatives(i1, i2, omega, theta, v1, v2, tau_l, motor)
    n_p = motor.n_p
    s = math.sin(n_p * theta)
    c = math.cos(n_p * theta)
    e = motor.lambda_m * omega * n_p  # back-EMF amplitude
    di1 = (-motor.R * i1 + e * s + v1) / motor.L
    di2 = (-motor.R * i2 - e * c + v2) / motor.L
    tau_e = motor.torque_factor * motor.lambda_m * n_p * (i2 * c - i1 * s)
    domega = (-motor.f * omega + tau_e - tau_l) / motor.j
    return di1, di2, domega, omega


def _salient_derivatives(
    i1: float,
    i2: float,
    omega: float,
    theta: float,
    v1: float,
    v2: float,
    tau_l: float,
    motor: MotorParams,
) -> tuple[float, float, float, float]:
    """The general (salient) right-hand side through the rotor frame."""
    n_p = motor.n_p
    s = math.sin(n_p * theta)
    c = math.cos(n_p * theta)
    i_d = c * i1 + s * i2
    i_q = -s * i1 + c * i2
    u_d = c * v1 + s * v2
    u_q = -s * v1 + c * v2
    w_e = n_p * omega
    if motor.saturates:
        return _saturated_derivatives(i_d, i_q, s, c, omega, u_d, u_q, tau_l, motor)
    did = (u_d - motor.R * i_d + w_e * motor.Lq * i_q) / motor.Ld
    diq = (u_q - motor.R * i_q - w_e * (motor.Ld * i_d + motor.lambda_m)) / motor.Lq
    di1 = c * did - s * diq - w_e * (s * i_d + c * i_q)
    di2 = s * did + c * diq + w_e * (c * i_d - s * i_q)
    tau_e = motor.torque_factor * n_p * i_q * (motor.lambda_m + (motor.Ld - motor.Lq) * i_d)
    domega = (-motor.f * omega + tau_e - tau_l) / motor.j
    return di1, di2, domega, omega


def _saturated_derivatives(
    i_d: float,
    i_q: float,
    s: float,
    c: float,
    omega: float,
    u_d: float,
    u_q: float,
    tau_l: float,
    motor: MotorParams,
) -> tuple[float, float, float, float]:
    """The salient right-hand side with a saturating q axis (:mod:`.saturation`)::

    L_d di_d/dt            = u_d - R i_d + omega_e psi_q(i_q)
    L_q,inc(i_q) di_q/dt   = u_q - R i_q - omega_e (L_d i_d + lambda_m)
    tau_e                  = K n_p ((L_d i_d + lambda_m) i_q - psi_q i_d)
    """
    psi_q, lq_inc = q_flux(i_q, motor)
    w_e = motor.n_p * omega
    psi_d = motor.Ld * i_d + motor.lambda_m
    did = (u_d - motor.R * i_d + w_e * psi_q) / motor.Ld
    diq = (u_q - motor.R * i_q - w_e * psi_d) / lq_inc
    di1 = c * did - s * diq - w_e * (s * i_d + c * i_q)
    di2 = s * did + c * diq + w_e * (c * i_d - s * i_q)
    tau_e = motor.torque_factor * motor.n_p * (psi_d * i_q - psi_q * i_d)
    domega = (-motor.f * omega + tau_e - tau_l) / motor.j
    return di1, di2, domega, omega


def electrical_torque(i_ab: np.ndarray, theta: np.ndarray, motor: MotorParams) -> np.ndarray:
    """tau_e [N m] for arrays i_ab (n, 2) and theta (n,): K lambda_m i^T C'(theta) plus,
    for a salient motor, the reluctance torque K n_p (L_d - L_q) i_d i_q."""
    ang = motor.n_p * np.asarray(theta)
    i_ab = np.asarray(i_ab)
    c = np.cos(ang)
    s = np.sin(ang)
    i_q = i_ab[:, 1] * c - i_ab[:, 0] * s
    if not motor.salient:
        return motor.torque_factor * motor.lambda_m * motor.n_p * i_q
    i_d = i_ab[:, 0] * c + i_ab[:, 1] * s
    if motor.saturates:
        psi_q = q_flux(i_q, motor)[0]
        return (
            motor.torque_factor
            * motor.n_p
            * ((motor.Ld * i_d + motor.lambda_m) * i_q - psi_q * i_d)
        )
    return motor.torque_factor * motor.n_p * i_q * (motor.lambda_m + (motor.Ld - motor.Lq) * i_d)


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

    From (4): K i^T v = K R |i|^2 + d/dt(K (L_d i_d^2 + L_q i_q^2) / 2) + omega tau_e
    (L_d = L_q = L in the paper's case; a saturating q axis stores int i_q d psi_q,
    :func:`~sensorless_speed.saturation.q_energy`), and from (5):
    omega tau_e = d/dt(j omega^2 / 2) + f omega^2 + tau_l omega.
    Returns the input energy and each term; ``residual`` is input minus their sum.
    """
    t = np.asarray(t, dtype=float)
    i_ab = np.asarray(i_ab, dtype=float)
    v_ab = np.asarray(v_ab, dtype=float)
    omega = np.asarray(omega, dtype=float)
    tau = motor.tau_l if tau_l is None else tau_l
    K = motor.torque_factor
    i2 = np.sum(i_ab**2, axis=1)
    e_in = K * np.trapezoid(np.sum(i_ab * v_ab, axis=1), t)
    e_cu = K * np.trapezoid(motor.R * i2, t)
    ang = motor.n_p * np.asarray(theta, dtype=float)[[0, -1]]
    i_d = i_ab[[0, -1], 0] * np.cos(ang) + i_ab[[0, -1], 1] * np.sin(ang)
    i_q = i_ab[[0, -1], 1] * np.cos(ang) - i_ab[[0, -1], 0] * np.sin(ang)
    if motor.saturates:
        w_q = q_energy(q_flux(i_q, motor)[0], motor)
        w_mag = K * (0.5 * motor.Ld * i_d**2 + w_q)
    else:
        w_mag = 0.5 * K * (motor.Ld * i_d**2 + motor.Lq * i_q**2)
    e_mag = w_mag[1] - w_mag[0]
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
