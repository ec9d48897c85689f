"""Sensored field-oriented control: dq current PI with decoupling, speed PI, MTPA.

A discrete-time controller run once per sample period T_s with the true rotor
angle and speed (a sensored drive: the estimator under test is never in the
loop). Design after Harnefors, Saarakkala and Hinkkanen, "Speed control of
electrical drives using classical control methods", IEEE Trans. Ind. Appl.
49(2), 2013, and the internal-model design of current controllers (Harnefors
and Nee, IEEE Trans. Ind. Appl. 34(1), 1998):

- current PI per axis with k_p = alpha_c L_{d,q}, k_i = alpha_c R and the
  decoupling feed-forward u_d += -omega_e L_q i_q, u_q += omega_e (L_d i_d +
  lambda_m): the closed loop is first order with bandwidth alpha_c (rise time
  10-90 % of ln 9 / alpha_c) when the delay is small against 1/alpha_c;
- speed PI with k_p = 2 alpha_s j, k_i = alpha_s^2 j (a double closed-loop pole
  at -alpha_s for an ideal torque loop), torque limited by the current limit
  along the MTPA curve, anti-windup by back-calculation;
- current references by MTPA, which for L_d = L_q is i_d = 0:
  i_d = (lambda_m - sqrt(lambda_m^2 + 4 dL^2 i_q^2)) / (2 dL), dL = L_q - L_d,
  the condition d tau / d angle = 0 at constant |i| (e.g. Morimoto et al.,
  IEEE Trans. Ind. Appl. 26(5), 1990);
- the voltage reference is limited to the linear modulation range u_dc/sqrt(3)
  (back-calculation again) and, with the one-period computational delay,
  rotated to the middle of the period in which it is applied (1.5 T_s ahead).
"""

from __future__ import annotations

import math

from .params import DriveParams, MotorParams, ParameterError


def mtpa_d_current(i_q: float, motor: MotorParams) -> float:
    """MTPA d-axis current [A] for a q-axis current i_q [A]; 0 for a non-salient motor."""
    dL = motor.Lq - motor.Ld
    if dL == 0:
        return 0.0
    lam = motor.lambda_m
    # the root of dL i_d^2 - lambda_m i_d - dL i_q^2 = 0 that vanishes as dL -> 0
    return -2.0 * dL * i_q * i_q / (lam + math.sqrt(lam * lam + 4.0 * dL * dL * i_q * i_q))


def mtpa_d_current_of_magnitude(i_s: float, motor: MotorParams) -> float:
    """Closed-form MTPA d current for the current magnitude i_s [A] (used by the tests)."""
    dL = motor.Lq - motor.Ld
    if dL == 0:
        return 0.0
    lam = motor.lambda_m
    return (lam - math.sqrt(lam * lam + 8.0 * dL * dL * i_s * i_s)) / (4.0 * dL)


def mtpa_currents_of_magnitude(i_s: float, motor: MotorParams) -> tuple[float, float]:
    """(i_d, i_q) [A] on the MTPA curve for the current magnitude i_s [A] (motoring)."""
    i_d = mtpa_d_current_of_magnitude(i_s, motor)
    return i_d, math.sqrt(max(i_s * i_s - i_d * i_d, 0.0))


def torque(i_d: float, i_q: float, motor: MotorParams) -> float:
    """Electrical torque [N m] of rotor-frame currents."""
    return motor.torque_factor * motor.n_p * i_q * (motor.lambda_m + (motor.Ld - motor.Lq) * i_d)


def mtpa_currents(tau: float, motor: MotorParams) -> tuple[float, float]:
    """(i_d, i_q) on the MTPA curve that give the torque tau [N m] (Newton's method)."""
    kt = motor.torque_factor * motor.n_p
    if tau == 0.0:
        return 0.0, 0.0
    dL = motor.Lq - motor.Ld
    lam = motor.lambda_m
    if lam > 0.0:
        i_q = tau / (kt * lam)
    else:  # a reluctance motor: i_d = |i_q| on MTPA, tau = kt (L_d - L_q) i_q^2
        i_q = math.copysign(math.sqrt(abs(tau) / (kt * abs(dL))), tau)
    if motor.Ld == motor.Lq:
        return 0.0, i_q
    for _ in range(30):
        root = math.sqrt(lam * lam + 4.0 * dL * dL * i_q * i_q)
        i_d = mtpa_d_current(i_q, motor)
        g = kt * i_q * (lam - dL * i_d) - tau
        dg = kt * ((lam - dL * i_d) + dL * dL * i_q * i_q / root)
        step = g / dg
        i_q -= step
        if abs(step) <= 1e-13 * (1.0 + abs(i_q)):
            break
    return mtpa_d_current(i_q, motor), i_q


def mtpa_max_torque(i_max: float, motor: MotorParams) -> float:
    """Largest torque [N m] on the MTPA curve within the current limit i_max [A]."""
    return torque(*mtpa_currents_of_magnitude(i_max, motor), motor)


class FocController:
    """The discrete controller; :meth:`step` maps one sample to the next voltage.

    Parameters
    ----------
    motor, drive
        The plant as the drive knows it (exact parameters) and the settings.
    sample_time : float
        Control period T_s [s].
    """

    def __init__(self, motor: MotorParams, drive: DriveParams, sample_time: float):
        a_c = drive.current_bandwidth
        if a_c * sample_time > 0.5:
            raise ParameterError(
                f"drive.current_bandwidth {a_c:g} rad/s is too high for the sample rate "
                f"{1 / sample_time:g} Hz: keep current_bandwidth / sample_rate <= 0.5"
            )
        self.motor = motor
        self.drive = drive
        self.realizable = drive.anti_windup == "realizable"
        self.Ts = sample_time
        self.kp_d = a_c * motor.Ld
        self.kp_q = a_c * motor.Lq
        self.ki = a_c * motor.R
        a_s = drive.speed_bandwidth
        self.kp_w = 2.0 * a_s * motor.j
        self.ki_w = a_s * a_s * motor.j
        self.tau_max = mtpa_max_torque(drive.i_max, motor)
        self.u_max = drive.u_dc / math.sqrt(3.0)
        self.lead = (1.5 if drive.computational_delay else 0.5) * sample_time
        self.int_d = 0.0
        self.int_q = 0.0
        self.int_w = 0.0
        #: When set, a fixed (i_d, i_q) reference [A] that bypasses the speed loop.
        self.current_override: tuple[float, float] | None = None
        self.i_ref = (0.0, 0.0)
        self.tau_ref = 0.0

    def _magnetized(self, id_ref: float, iq_ref: float) -> tuple[float, float]:
        i_mag = self.drive.magnetizing_current
        if i_mag > 0.0 and id_ref < i_mag:
            id_ref = i_mag  # a reluctance motor's flux at light load
        return id_ref, iq_ref

    def torque_control(self, i_s: float) -> None:
        """Follow the current magnitude i_s [A] on the MTPA curve (no speed loop)."""
        self.current_override = self._magnetized(*mtpa_currents_of_magnitude(i_s, self.motor))

    def step(
        self, i1: float, i2: float, theta: float, omega: float, omega_ref: float
    ) -> tuple[float, float]:
        """Voltage reference (alpha, beta) [V] from the sampled current and the rotor state."""
        m = self.motor
        if self.current_override is None:
            e_w = omega_ref - omega
            tau = self.kp_w * e_w + self.int_w
            tau_lim = min(max(tau, -self.tau_max), self.tau_max)
            self.int_w += self.Ts * self.ki_w * e_w + (tau_lim - tau)
            self.tau_ref = tau_lim
            id_ref, iq_ref = self._magnetized(*mtpa_currents(tau_lim, m))
        else:
            id_ref, iq_ref = self.current_override
        self.i_ref = (id_ref, iq_ref)
        th = m.n_p * theta
        c = math.cos(th)
        s = math.sin(th)
        i_d = c * i1 + s * i2
        i_q = -s * i1 + c * i2
        w_e = m.n_p * omega
        e_d = id_ref - i_d
        e_q = iq_ref - i_q
        u_d = self.kp_d * e_d + self.int_d - w_e * m.Lq * i_q
        u_q = self.kp_q * e_q + self.int_q + w_e * (m.Ld * i_d + m.lambda_m)
        mag = math.hypot(u_d, u_q)
        scale = 1.0 if mag <= self.u_max else self.u_max / mag
        if self.realizable:
            # the realizable reference: the integrators see the error that the limited
            # voltage realizes, e + (u_lim - u) / k_p (Harnefors and Nee 1998)
            self.int_d += self.Ts * self.ki * (e_d + (scale - 1.0) * u_d / self.kp_d)
            self.int_q += self.Ts * self.ki * (e_q + (scale - 1.0) * u_q / self.kp_q)
        else:  # the whole excess back to the integrators
            self.int_d += self.Ts * self.ki * e_d + (scale - 1.0) * u_d
            self.int_q += self.Ts * self.ki * e_q + (scale - 1.0) * u_q
        u_d *= scale
        u_q *= scale
        # rotate to the middle of the period in which the voltage acts
        th += w_e * self.lead
        c = math.cos(th)
        s = math.sin(th)
        return c * u_d - s * u_q, s * u_d + c * u_q
