"""A warming motor in the simulator (sensorless_speed.thermal): R and lambda_m follow the
scenario's temperature profiles, against closed forms read off the drive's own voltage.

- Magnets: the dynamometer turns the motor at constant speed while the drive holds zero
  current; the voltage is then the back-EMF omega_e lambda_m(t) (ZOH converter, no dead
  time, no noise), so |u| / omega_e is the flux the profile gives.
- Winding: at standstill with a constant current the voltage is R(t) i.
The drive keeps its cold model: a warm motor is what biases its observers, not its
current loop.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from sensorless_speed.motors import TABLE_1_FOC
from sensorless_speed.params import MotorParams, ParameterError
from sensorless_speed.scenarios import foc_dynamometer
from sensorless_speed.simulate import simulate
from sensorless_speed.thermal import ALPHA_COPPER, ALPHA_NDFEB, warm_motor

MOTOR = MotorParams()  # Table 1, non-salient
DRIVE = TABLE_1_FOC


def test_the_back_emf_follows_the_magnets_temperature():
    # 60 K over 0.5 s (a fast ramp: the electrical dynamics are much faster still)
    sc = foc_dynamometer(
        duration=0.7,
        speed_times=(0.0,),
        speed_values=(20.0,),
        current_times=(0.0,),
        current_values=(0.0,),
        magnet_rise_times=(0.1, 0.6),
        magnet_rise_values=(0.0, 60.0),
    )
    s = simulate(sc, MOTOR, DRIVE, sample_rate=4000.0)
    w_e = MOTOR.n_p * 20.0
    flux = np.hypot(s.v_ab[:, 0], s.v_ab[:, 1]) / w_e
    for t, rise in ((0.09, 0.0), (0.35, 30.0), (0.65, 60.0)):
        k = np.searchsorted(s.t, t)
        expected = MOTOR.lambda_m * (1.0 + ALPHA_NDFEB * rise)
        assert flux[k] == pytest.approx(expected, rel=2e-3), t
    # 60 K: 7.2 % less flux, the torque of a given current with it
    assert flux[np.searchsorted(s.t, 0.65)] / flux[np.searchsorted(s.t, 0.09)] == pytest.approx(
        1.0 + 60.0 * ALPHA_NDFEB, rel=2e-3
    )


def test_the_resistive_drop_follows_the_windings_temperature():
    sc = foc_dynamometer(
        duration=0.7,
        speed_times=(0.0,),
        speed_values=(0.0,),
        current_times=(0.0,),
        current_values=(5.0,),
        winding_rise_times=(0.1, 0.6),
        winding_rise_values=(0.0, 60.0),
    )
    s = simulate(sc, MOTOR, DRIVE, sample_rate=4000.0)
    for t, rise in ((0.09, 0.0), (0.35, 30.0), (0.65, 60.0)):
        k = np.searchsorted(s.t, t)
        resistance = np.hypot(*s.v_ab[k]) / np.hypot(*s.i_ab[k])
        expected = MOTOR.R * (1.0 + ALPHA_COPPER * rise)
        assert resistance == pytest.approx(expected, rel=3e-3), t


def test_without_a_profile_the_record_is_the_cold_motors_bit_for_bit():
    sc = foc_dynamometer(duration=0.1)
    a = simulate(sc, MOTOR, DRIVE, sample_rate=4000.0)
    from dataclasses import replace

    b = simulate(
        replace(sc, magnet_rise_times=(0.0,), magnet_rise_values=(0.0,)), MOTOR, DRIVE, 4000.0
    )
    assert np.array_equal(a.v_ab, b.v_ab) and np.array_equal(a.i_ab, b.i_ab)


def test_warm_motor_and_bad_profiles():
    m = warm_motor(MOTOR, 100.0, 100.0)
    assert m.R == pytest.approx(MOTOR.R * 1.393)
    assert m.lambda_m == pytest.approx(MOTOR.lambda_m * 0.88)
    assert math.isclose(warm_motor(MOTOR, 0.0, 0.0).R, MOTOR.R)
    with pytest.raises(ParameterError, match="magnet_rise"):
        foc_dynamometer(magnet_rise_times=(0.0, 1.0), magnet_rise_values=(0.0,))
