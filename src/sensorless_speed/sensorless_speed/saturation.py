"""Magnetic saturation of the q axis: the flux psi_q(i_q) of a saturating motor.

The algebraic magnetic model of Hinkkanen et al., "Sensorless self-commissioning of
synchronous reluctance motors at standstill without rotor locking", IEEE Trans. Ind.
Appl. 53(3), 2017, eq. (3), on the q axis alone and with its exponent T = 1 (the value
it fits to its 6.7-kW SynRM's q axis; d axis and cross-saturation left out), gives the
current from the flux::

    i_q = (a_q0 + a_qq |psi_q|) psi_q,      a_q0 = 1 / L_q

so that the apparent inductance psi_q / i_q = 1 / (a_q0 + a_qq |psi_q|) falls from L_q as
the current rises, and the incremental one d psi_q / d i_q = 1 / (a_q0 + 2 a_qq |psi_q|)
falls twice as fast. The quadratic inverts in closed form::

    psi_q = sign(i_q) 2 |i_q| / (a_q0 + sqrt(a_q0^2 + 4 a_qq |i_q|))

(the root that vanishes with i_q, written without cancellation). a_qq comes from the
apparent inductance rho L_q at the current i_s (``MotorParams.saturation_ratio`` and
``saturation_current``): with psi_s = rho L_q i_s, a_qq = (1/rho - 1) a_q0 / psi_s.
"""

from __future__ import annotations

from .params import MotorParams


def a_qq(motor: MotorParams) -> float:
    """The saturation coefficient a_qq [A / Wb^2] (0 for a motor that does not saturate)."""
    if not motor.saturates:
        return 0.0
    rho = motor.saturation_ratio
    psi_s = rho * motor.Lq * motor.saturation_current
    return (1.0 / rho - 1.0) / (motor.Lq * psi_s)


def q_flux(i_q, motor: MotorParams):
    """(psi_q [Wb], incremental inductance d psi_q / d i_q [H]) at the q current i_q [A]
    (a float, or an array: the same operations serve both)."""
    a0 = 1.0 / motor.Lq
    aqq = a_qq(motor)
    if aqq == 0.0:
        return motor.Lq * i_q, motor.Lq
    # the numerator carries i_q's sign
    psi = 2.0 * i_q / (a0 + (a0 * a0 + 4.0 * aqq * abs(i_q)) ** 0.5)
    return psi, 1.0 / (a0 + 2.0 * aqq * abs(psi))


def q_energy(psi_q, motor: MotorParams):
    """Magnetic energy of the q axis, int i_q d psi_q = a_q0 psi^2/2 + a_qq |psi|^3/3 [J per
    unit torque factor] (a float or an array)."""
    return 0.5 * psi_q * psi_q / motor.Lq + a_qq(motor) * abs(psi_q) ** 3 / 3.0


def apparent_q_inductance(i_q: float, motor: MotorParams) -> float:
    """psi_q / i_q [H] at i_q [A] (L_q at 0)."""
    if i_q == 0.0:
        return motor.Lq
    return q_flux(i_q, motor)[0] / i_q
