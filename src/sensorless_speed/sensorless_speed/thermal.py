"""A warming motor: its winding resistance and magnet flux as functions of temperature.

Linear in the temperature rise above the one the motor's parameters hold at (the
reversible part; no demagnetisation):

    R(dT_w)        = R (1 + ALPHA_COPPER dT_w)
    lambda_m(dT_m) = lambda_m (1 + ALPHA_NDFEB dT_m)

ALPHA_COPPER: annealed copper's resistance temperature coefficient at 20 degC, 0.393 %/K
(IEC 60028, the international standard of resistance for copper). ALPHA_NDFEB: the
reversible temperature coefficient of a sintered NdFeB magnet's remanence, -0.12 %/K, at
the steep end of the -0.09 to -0.12 %/K that NdFeB grades span (magnet materials:
Hendershot and Miller, *Design of Brushless Permanent-Magnet Machines*, 2nd ed., 2010,
ch. 3); the flux linkage of a magnet-excited motor follows its magnets' remanence. So a
60-K rise costs about 7 % of the flux and adds 24 % to the resistance: what biases every
model-based observer of a warm motor.

The scenario gives the rises as profiles (``Scenario.winding_rise_times/values``,
``magnet_rise_times/values``); the simulators integrate the motor at
:func:`motor_at` of each period's start, the drive's controller keeps the cold model (a
drive's parameters are its commissioning's).
"""

from __future__ import annotations

from dataclasses import replace

from .params import MotorParams
from .scenarios import Scenario, profile_at

#: Temperature coefficient of annealed copper's resistance at 20 degC [1/K] (IEC 60028).
ALPHA_COPPER = 3.93e-3
#: Reversible temperature coefficient of sintered NdFeB's remanence [1/K] (the steep end of
#: the grades' -0.09 to -0.12 %/K).
ALPHA_NDFEB = -1.2e-3


def warm_motor(motor: MotorParams, winding_rise: float, magnet_rise: float) -> MotorParams:
    """The motor with its winding ``winding_rise`` and its magnets ``magnet_rise`` [K]
    above the temperature its parameters hold at."""
    return replace(
        motor,
        R=motor.R * (1.0 + ALPHA_COPPER * winding_rise),
        lambda_m=motor.lambda_m * (1.0 + ALPHA_NDFEB * magnet_rise),
    )


def warms(scenario: Scenario) -> bool:
    """The scenario has a temperature profile."""
    return bool(scenario.winding_rise_times or scenario.magnet_rise_times)


def rises_at(scenario: Scenario, t: float) -> tuple[float, float]:
    """(winding, magnet) temperature rise at time t [K]; 0 without a profile."""
    w = m = 0.0
    if scenario.winding_rise_times:
        w = profile_at(scenario.winding_rise_times, scenario.winding_rise_values, t)
    if scenario.magnet_rise_times:
        m = profile_at(scenario.magnet_rise_times, scenario.magnet_rise_values, t)
    return w, m


def motor_at(motor: MotorParams, scenario: Scenario, t: float) -> MotorParams:
    """The motor at time t of the scenario (the motor itself without a profile)."""
    if not warms(scenario):
        return motor
    return warm_motor(motor, *rises_at(scenario, t))
