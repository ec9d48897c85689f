"""hybrid: frequency corrected by a model-based flux observer (tracking/model_observer.py).

The observer against a closed form (the exact hold-equivalent signals of a salient motor
turning at constant speed under load: it must find the speed and the angle); the fusion
on the traction bench, where the parameter-free law lags the ramp's corner and the
torque step at 0.1 pu, with seed 3 (the method was developed on seed 0); and on motors
it was not tuned for, where it must be ``frequency`` or better: the IPM's 3-pu/s ramp
through zero and the robot-joint motor, with and without the dead-time voltage; and
``frequency`` sample for sample where it has no model it can trust.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from records import foc_record
from sensorless_speed.cases import CASE_WINDOWS
from sensorless_speed.estimators import estimate, make_estimator
from sensorless_speed.metrics import window_errors
from sensorless_speed.motors import TRACTION
from sensorless_speed.params import EstimatorParams, ParameterError
from sensorless_speed.tracking import mean_sign_uncertainty

from sensorless_speed import tracking


def _exact_signals(motor, w_e, i_dq, fs):
    """A salient motor at constant electrical speed w_e carrying the dq currents ``i_dq``
    (complex, one a sample): the voltage that, held in stator coordinates over each step
    (the resistive drop held in rotor coordinates, as the observer discretises), moves the
    stator flux exactly from one sample's L_d i_d + lambda_m + j L_q i_q to the next's."""
    h = 1.0 / fs
    t = np.arange(len(i_dq)) * h
    psi = motor.Ld * i_dq.real + motor.lambda_m + 1j * motor.Lq * i_dq.imag
    phi = np.exp(-1j * w_e * h)
    gamma = (1.0 - phi) / (1j * w_e)
    nxt = np.r_[psi[1:], psi[-1]]
    u_dq = ((nxt + gamma * motor.R * i_dq) / phi - psi) / h
    rot = np.exp(1j * w_e * t)
    i_ab, u_ab = rot * i_dq, rot * u_dq
    return t, np.column_stack((i_ab.real, i_ab.imag)), np.column_stack((u_ab.real, u_ab.imag))


def test_the_observer_finds_speed_and_angle_of_a_salient_motor_under_load():
    """The traction motor (L_q / L_d 3.2) at 0.1 pu, its current ramped from zero to 144 A
    on MTPA-like dq values over 0.2 s and held: the observer settles at the true speed
    and the rotor's angle to rounding (the signals are the observer's own discretisation
    of the motor, a voltage held over the step after its stamp: voltage_delay half a
    period, so any error in its equations shows). Started at full load from the
    magnet's flux on the d axis it settled 158 degrees off instead (measured): an
    observer of a salient motor must start where the load does not hide the rotor, as a
    drive's start gives it."""
    w_e = 94.25  # rad/s electrical
    fs, n = 10000.0, 8000
    k = np.arange(n)
    i_dq = complex(-80.0, 120.0) * np.clip((k - 1000) / 2000.0, 0.0, 1.0)
    t, i_ab, v_ab = _exact_signals(TRACTION, w_e, i_dq, fs)
    e = make_estimator(TRACTION, EstimatorParams(method="hybrid", voltage_delay=0.5 / fs))
    e.update(t, i_ab, v_ab)
    d = e.diagnostics()
    assert d["model_speed"] == pytest.approx(w_e / TRACTION.n_p, rel=1e-6)
    err = (e.rotor_angle() - w_e * t[-1] + math.pi) % (2 * math.pi) - math.pi
    assert abs(err) < 1e-6
    assert e.omega_hat == pytest.approx(w_e / TRACTION.n_p, rel=1e-3)


def test_the_mean_sign_uncertainty_is_its_closed_form_over_a_period():
    """(12 / pi^1.5) sigma / |i| against the mean over one period of the three phases'
    1 - erf^2 (numerically), for |i| of 5, 20 and 100 sigma."""
    from scipy.special import erf

    noise = 2.0 * 0.4**2  # sigma 0.4 A a phase
    sigma = 0.4
    phi = np.linspace(0.0, 2.0 * np.pi, 200001)
    for ratio, tol in ((5.0, 0.02), (20.0, 0.002), (100.0, 1e-4)):
        i = ratio * sigma
        q = sum(
            1.0 - erf(i * np.cos(phi - 2.0 * np.pi * k / 3.0) / (np.sqrt(2.0) * sigma)) ** 2
            for k in range(3)
        ).mean()
        assert mean_sign_uncertainty(i, noise) == pytest.approx(q, rel=tol)
    assert mean_sign_uncertainty(0.0, noise) == 3.0
    assert mean_sign_uncertainty(10.0, math.inf) == 3.0


#: Traction bench, seed 3, hybrid given the true model and the inverter's 6 V: the
#: windows where the parameter-free law lags (measured 2026-12-25; frequency: 87.8 %,
#: 45.7 %, 10.9 %, 5.8 %). Asserted at 1.5x.
MEASURED = {
    "corner 0.1 pu +20 ms": 0.0222,
    "corner 0.1 pu +100 ms": 0.0137,
    "step 0.1 pu +20 ms": 0.0417,
}


@pytest.fixture(scope="module")
def traction():
    # test_traction.py's record (one simulation a run): the corner at 0.1 pu and the
    # first 50 ms after the torque step at 3.4 s
    s, motor, _plant, drive, _, fs = foc_record("foc_traction", seed=3, duration=3.45)
    u_dt = drive.u_dc * drive.dead_time * fs
    freq = estimate(s.t, s.i_ab, s.v_ab, motor, EstimatorParams(method="frequency"))
    return s, motor, u_dt, freq


def test_the_model_carries_the_corner_and_the_torque_step_at_low_speed(traction):
    s, motor, u_dt, freq = traction
    windows, floor = CASE_WINDOWS["foc_traction"]
    windows = [w for w in windows if w[2] is not None and w[2] <= 3.4]
    windows.append(("step 0.1 pu +20 ms", 3.42, 3.45))  # the record ends at 3.45 s
    p = EstimatorParams(method="hybrid", dead_time_voltage=u_dt)
    r = make_estimator(motor, p).update(s.t, s.i_ab, s.v_ab)
    err = window_errors(s.t, r.omega_hat, s.omega, windows, floor)
    ref = window_errors(s.t, freq.omega_hat, s.omega, windows, floor)
    for name, measured in MEASURED.items():
        assert err[name] < 1.5 * measured, (name, err[name])
    # everywhere else it is frequency's, within 5 %
    for name in set(err) - set(MEASURED):
        assert err[name] <= 1.05 * ref[name] + 1e-6, (name, err[name], ref[name])
    # the rotor angle, where the model is in use under load (0.1 pu, 144 A): against the
    # truth, with the start's offset of the estimate's pole pitch removed
    loaded = (s.t > 2.2) & (s.t < 2.4)
    d = np.angle(np.exp(1j * (r.angle[loaded] - motor.n_p * s.theta[loaded])))
    assert np.sqrt(np.mean((d - np.angle(np.mean(np.exp(1j * d)))) ** 2)) < 0.02


def test_without_a_model_it_can_trust_it_is_frequency_sample_for_sample(traction):
    """Not given the dead-time voltage, the traction motor's model is off by the 8 V the
    inverter takes at 0.1 pu (its flux correction supplies them: more than MODEL_ANGLE of
    the back-EMF); given only n_p (the other parameters Table 1's defaults, lambda_m six
    times too large), or lambda_m 20 % high, its voltage is off too: in each case
    hybrid's estimate is frequency's, bit for bit."""
    from dataclasses import replace

    from sensorless_speed.params import MotorParams

    s, motor, u_dt, freq = traction
    given_np = MotorParams(n_p=motor.n_p, scaling=motor.scaling)
    for m, dead_time_voltage in (
        (motor, 0.0),
        (given_np, u_dt),
        (replace(motor, lambda_m=1.2 * motor.lambda_m), u_dt),
    ):
        p = EstimatorParams(method="hybrid", dead_time_voltage=dead_time_voltage)
        r = estimate(s.t, s.i_ab, s.v_ab, m, p)
        assert np.array_equal(r.omega_hat, freq.omega_hat), (m, dead_time_voltage)


@pytest.mark.parametrize("case", ["foc_ramps_ipm", "foc_robot_joint"])
def test_on_motors_it_was_not_tuned_for_it_is_no_worse_than_frequency(case):
    """The IPM's ramps (3 pu/s through zero, where a model cannot see the rotor) and the
    14-pole robot-joint motor at 20 kHz, with the dead-time voltage given and not: no
    window worse than frequency's by more than 5 %."""
    s, motor, _plant, drive, _, fs = foc_record(case)
    windows, floor = CASE_WINDOWS[case]
    ref = window_errors(
        s.t,
        estimate(s.t, s.i_ab, s.v_ab, motor, EstimatorParams(method="frequency")).omega_hat,
        s.omega,
        windows,
        floor,
    )
    for u_dt in (0.0, drive.u_dc * drive.dead_time * fs):
        p = EstimatorParams(method="hybrid", dead_time_voltage=u_dt)
        r = estimate(s.t, s.i_ab, s.v_ab, motor, p)
        err = window_errors(s.t, r.omega_hat, s.omega, windows, floor)
        for name in err:
            assert err[name] <= 1.05 * ref[name] + 1e-6, (u_dt, name, err[name], ref[name])


def test_diagnostics_say_which_source_carries_the_estimate(traction):
    s, motor, u_dt, _ = traction
    e = make_estimator(motor, EstimatorParams(method="hybrid", dead_time_voltage=u_dt))
    weights = []
    for a, b in ((0.0, 2.101), (2.101, 2.12), (2.12, 3.3)):
        sel = (s.t >= a) & (s.t < b)
        e.update(s.t[sel], s.i_ab[sel], s.v_ab[sel])
        weights.append(e.diagnostics()["model_weight"])
    d = e.diagnostics()
    assert set(d) >= {"bandwidth", "model_weight", "model_speed", "model_bias"}
    assert weights[0] == 0.0  # before the corner: the parameter-free rate alone
    assert weights[1] == 1.0  # 20 ms after it: the model's
    assert weights[2] == 0.0  # at idle (no current): the parameter-free rate alone
    assert 0.0 <= d["model_weight"] <= 1.0


def test_a_motor_without_a_magnet_is_refused():
    from dataclasses import replace

    with pytest.raises(ParameterError, match="magnet"):
        make_estimator(replace(TRACTION, lambda_m=0.0), EstimatorParams(method="hybrid"))


def test_state_slots_are_declared_once():
    assert tracking.MODEL == len(tracking.fresh_model(0.0, 1.0))
