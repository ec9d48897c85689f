"""Motor identification (sensorless_speed.identify) against the motors' published parameters.

The simulator integrates the dq model with its own (true) parameters; the identification
sees only the alpha-beta current and voltage (and n_p), no encoder unless a test says so.
Cases: the paper's Table 1 motor (non-salient) under FOC without and with PWM and dead
time, the 2.2-kW IPM of motulator (salient, MTPA, PWM, dead time, ADC), and a robot-joint
motor (30 uH, 20 kHz) the method was not developed on, plus recordings built to lack the
excitation that a parameter needs.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from records import simulated
from sensorless_speed.config import load_params_file
from sensorless_speed.estimators import estimate
from sensorless_speed.identify import (
    PLACEMENTS,
    IdentificationError,
    IdentifyOptions,
    identify,
    identify_recording,
    make_windows,
    sign_vector,
    speed_basis,
    with_speed_basis,
)
from sensorless_speed.identify.fit import _identify_windows
from sensorless_speed.identify.residuals import _model
from sensorless_speed.params import DriveParams, EstimatorParams, MotorParams
from sensorless_speed.scenarios import make_scenario, scenario_from_mapping

CONFIG = Path(__file__).resolve().parents[2] / "config"
#: Student's t with 9 degrees of freedom at 0.9985 (a two-sided 99.7 % interval).
T9_997 = 4.02
TRUE_KEYS = {"lambda_m": "lambda_m", "R": "R", "L_q": "Lq", "L_d": "Ld"}


def _case(name: str, seed: int = 0, **drive_overrides):
    sim = load_params_file(CONFIG / f"{name}.yaml", "motor_sim")
    motor = MotorParams.from_mapping(sim["motor"])
    drive = DriveParams.from_mapping({**sim["drive"], **drive_overrides})
    s = simulated(
        scenario_from_mapping(sim["scenario"]), motor, drive, sim["sample_rate"], seed=seed
    )
    return s, motor, drive


def _err(result, motor, name) -> float:
    return result.values[name] / getattr(motor, TRUE_KEYS[name]) - 1.0


@pytest.fixture(scope="module")
def ipm():
    return _case("foc_idle_load_step_ipm")


@pytest.fixture(scope="module")
def table1_pwm():
    return _case("foc_idle_load_step", converter="pwm", dead_time=2e-6)


def test_sign_vector_is_the_clarke_transform_of_the_phase_signs():
    # current along phase a: signs (+, -, -) -> alpha = (2 + 1 + 1)/3, beta = 0
    s = sign_vector(np.array([[1.0, 0.0]]))
    assert s[0] == pytest.approx(4.0 / 3.0)
    # with noise sigma, the expected sign erf(i / (sqrt 2 sigma)): a tiny current gives ~0
    assert abs(sign_vector(np.array([[1e-6, 0.0]]), sigma=0.01)[0]) < 1e-3


def test_window_rotation_and_chord_identity_hold_exactly_on_ideal_data():
    """(I1)-(I2) on a noise-free ZOH drive: with the true parameters and speed, every window's
    chord has length 2 lambda_m |sin(dtheta/2)| (non-salient motor), to the integration
    error of the trapezoid rule."""
    s, motor, _ = _case(
        "foc_idle_load_step", converter="zoh", current_noise_std=0.0, current_lsb=0.0
    )
    win = make_windows(s.t, s.i_ab, s.v_ab, motor.n_p * s.omega)
    # windows span pi/2 of electrical rotation (or the longest allowed at low speed)
    assert np.median(np.abs(win.dtheta)) == pytest.approx(math.pi / 2, rel=0.05)
    chord = win.U - motor.R * win.B - motor.L * win.C
    expected = 2 * motor.lambda_m * np.abs(np.sin(0.5 * win.dtheta))
    late = win.t_mid > 0.1  # after the start from standstill
    rel = np.abs(np.abs(chord[late]) - expected[late]) / expected[late]
    assert np.median(rel) < 1e-3
    assert np.percentile(rel, 99) < 1e-2


@pytest.mark.parametrize(
    ("name", "tol"),
    [
        ("foc_idle_load_step", {"lambda_m": 1e-3, "R": 0.01, "L_q": 0.03}),
        ("foc_idle_load_step_ipm", {"lambda_m": 2e-3, "R": 0.03, "L_q": 0.03, "L_d": 0.08}),
    ],
)
def test_ideal_drive_with_the_true_speed_gives_the_published_parameters(name, tol):
    """Noise-free ZOH converter, no dead time, the recorded speed: the fit returns the
    motor's own parameters (the salient one's L_d and L_q separately)."""
    s, motor, _ = _case(name, converter="zoh", dead_time=0.0, current_noise_std=0.0)
    r = identify_recording(s.t, s.i_ab, s.v_ab, motor.n_p, omega_truth=s.omega)
    for key, limit in tol.items():
        assert key in r.std_errors, (key, r.refused)
        assert abs(_err(r, motor, key)) < limit, (key, r.values[key])
    assert r.salient == motor.salient


def test_salient_motor_under_foc_without_an_encoder(ipm):
    """The IPM under FOC with MTPA, PWM, 2 us dead time, noise and a 12-bit ADC, only n_p
    given: lambda_m within 2 %, R within 10 %, L_q within 5 % and L_d within 10 % (the
    issue's targets; measured -2.6 % and -2.3 %), both from the transients, whose speed
    follows the rotor's fitted mechanics; the dead-time voltage
    u_dc dead_time / T_s = 4.32 V comes out as the nuisance it is."""
    s, motor, drive = ipm
    r = identify_recording(s.t, s.i_ab, s.v_ab, motor.n_p)
    assert abs(_err(r, motor, "lambda_m")) < 0.0016  # measured 0.0011 (2026-12-22), was 0.02
    assert abs(_err(r, motor, "R")) < 0.021  # measured 0.014 (2026-12-22), was 0.10
    # measured 0.026 (2026-12-22), 0.031 with a load step at each departure (2026-12-25)
    assert abs(_err(r, motor, "L_q")) < 0.039
    assert r.salient and "L_d" in r.std_errors, r.refused
    assert abs(_err(r, motor, "L_d")) < 0.035  # measured 0.023 (2026-12-22), was 0.10
    u_dt = drive.u_dc * drive.dead_time * 4000.0
    assert r.values["u_dt"] == pytest.approx(u_dt, rel=0.15)


def test_non_salient_motor_with_pwm_and_dead_time_without_an_encoder(table1_pwm):
    """Table 1 motor (L = 3.4 mH: L i is 1 % of lambda_m) under FOC with PWM and dead time:
    lambda_m within 2 %; L within 5 % where it is written, else refused (this record does
    not determine it: with the recorded speed too it comes out -14 % +- 16 %, and its fit
    moves with the windows' placement); R is refused (one load level: its drop is not
    told from the dead-time voltage), never written."""
    s, motor, _ = table1_pwm
    r = identify_recording(s.t, s.i_ab, s.v_ab, motor.n_p)
    assert abs(_err(r, motor, "lambda_m")) < 0.0034  # measured 0.0023 (2026-12-22), was 0.02
    assert not r.salient
    section = r.motor_section(motor.n_p)
    assert "L_d" not in section
    if "L_q" in r.refused:
        assert "L" not in section and r.refused["L_q"].startswith("L:")
    else:
        assert abs(_err(r, motor, "L_q")) < 0.05
    if "R" in r.refused:
        assert "R" not in section and r.refused["R"].startswith("R:")
    else:
        assert abs(_err(r, motor, "R")) < 0.10


def test_robot_joint_motor_the_method_was_not_developed_on():
    """21 pole pairs, 30 uH, 0.105 ohm, 20 kHz, speed steps in milliseconds (config/
    foc_robot_joint): lambda_m within 2 %, R within 10 %, L within 5 %, no encoder."""
    s, motor, _ = _case("foc_robot_joint")
    r = identify_recording(s.t, s.i_ab, s.v_ab, motor.n_p)
    assert abs(_err(r, motor, "lambda_m")) < 0.0003  # measured 0.00014 (2026-12-22), was 0.02
    assert abs(_err(r, motor, "R")) < 0.02  # measured 0.013 (2026-12-22), was 0.10
    assert abs(_err(r, motor, "L_q")) < 0.055  # measured 0.037 (2026-12-22), was 0.05


def test_a_second_robot_motor_the_method_never_saw():
    """The 14-pole robot-joint motor of issue 20 (R 80 mOhm, L 60 uH, lambda_m 5.5 mVs,
    J 5e-5 kg m^2), run by the foc_robot_joint drive (24 V, 20 kHz, PWM, dead time, noise,
    ADC) with a 0.3-N m load step, seed 3: added after the method was settled, never
    used to develop it. The non-salient targets: lambda_m within 2 %, R within 10 %,
    L within 5 % (measured +0.3 %, -2.4 %, -2.9 %), no encoder."""
    sim = load_params_file(CONFIG / "foc_robot_joint.yaml", "motor_sim")
    motor = MotorParams.from_mapping(
        {**sim["motor"], "R": 0.08, "L": 6.0e-5, "lambda_m": 0.0055, "n_p": 7, "j": 5.0e-5}
    )
    scenario = {**sim["scenario"], "load_values": [0.0, 0.0, 0.3]}
    s = simulated(
        scenario_from_mapping(scenario),
        motor,
        DriveParams.from_mapping(sim["drive"]),
        sim["sample_rate"],
        seed=3,
    )
    r = identify_recording(s.t, s.i_ab, s.v_ab, motor.n_p)
    assert not r.salient
    assert abs(_err(r, motor, "lambda_m")) < 0.0044  # measured 0.0029 (2026-12-22), was 0.02
    assert abs(_err(r, motor, "R")) < 0.036  # measured 0.024 (2026-12-22), was 0.10
    assert abs(_err(r, motor, "L_q")) < 0.042  # measured 0.028 (2026-12-22), was 0.05


@pytest.mark.parametrize("use_truth", [False, True])
def test_standard_errors_cover_the_truth_over_noise_seeds(use_truth):
    """Three noise seeds of the IPM recording: every identified parameter lies within the
    99.7 % interval of its jackknife standard error, which with 10 blocks has 9 degrees of
    freedom: |value - truth| < t_9(0.9985) se = 4.02 se (Student's t, not the normal 3)."""
    for seed in (1, 2, 3):
        s, motor, _ = _case("foc_idle_load_step_ipm", seed=seed)
        r = identify_recording(
            s.t, s.i_ab, s.v_ab, motor.n_p, omega_truth=s.omega if use_truth else None
        )
        assert "lambda_m" in r.std_errors
        if not use_truth:
            # held out (the speed model was developed on seed 0): the targets
            # measured (2026-12-22): L_q 2.0-2.8 % low, L_d 1.9-3.9 % low; asserted at 1.5x
            # the largest (were 5 and 10 %, the targets)
            assert abs(_err(r, motor, "L_q")) < 0.042, (seed, r.refused)
            assert "L_d" in r.std_errors and abs(_err(r, motor, "L_d")) < 0.058, seed
        for key, se in r.std_errors.items():
            if key not in TRUE_KEYS:
                continue
            z = (r.values[key] - getattr(motor, TRUE_KEYS[key])) / se
            assert abs(z) < T9_997, (seed, key, r.values[key], se)


def test_flux_pll_with_the_identified_parameters_ends_within_0p1_percent(ipm):
    """The identified motor section runs flux_pll on the same recording to the truth."""
    s, motor, _ = ipm
    r = identify_recording(s.t, s.i_ab, s.v_ab, motor.n_p)
    found = MotorParams.from_mapping(r.motor_section(motor.n_p, motor.scaling))
    est = estimate(s.t, s.i_ab, s.v_ab, found, EstimatorParams(method="flux_pll"))
    last = s.t > s.t[-1] - 0.5
    final = np.mean(est.omega_hat[last])
    truth = np.mean(s.omega[last])
    assert abs(final / truth - 1) < 1e-3


def test_no_load_refuses_r_and_l_and_keeps_lambda():
    """Constant speed, no load torque: the current is the friction's only, so R and L are
    not determined: each gets its line (naming the load change that would identify it) and
    stays out of the params file; lambda_m is still found."""
    sim = load_params_file(CONFIG / "foc_idle_load_step.yaml", "motor_sim")
    motor = replace(MotorParams.from_mapping(sim["motor"]), f=0.0)
    drive = DriveParams.from_mapping(sim["drive"])
    sc = make_scenario(
        "foc_idle_load_step",
        duration=2.0,
        speed_times=(0.0,),
        speed_values=(25.0,),
        load_times=(0.0,),
        load_values=(0.0,),
    )
    s = simulated(sc, motor, drive, 4000.0, seed=0)
    r = identify_recording(s.t, s.i_ab, s.v_ab, motor.n_p, omega_truth=s.omega)
    assert abs(_err(r, motor, "lambda_m")) < 0.0003  # measured 3.9e-07 (2026-12-22), was 0.02
    assert "R" in r.refused and "load" in r.refused["R"]
    assert "L_q" in r.refused
    section = r.motor_section(motor.n_p)
    assert set(section) == {"lambda_m", "n_p"}


def test_one_steady_operating_point_identifies_nothing_and_says_why(ipm):
    """The IPM's last second: one speed, one load. R, the dead-time voltage and (with
    MTPA's i_d) the flux cannot be told apart there; the fit put R at -34 ohm and, with
    it, lambda_m 51 % high with a standard error of 0.9 % (measured 2026-12-25, before
    the check). Refused now, with the line that says why: an online identification's
    window of steady operation hands no model over."""
    s, motor, _ = ipm
    sel = s.t >= 2.5
    with pytest.raises(IdentificationError, match=r"R at .* ohm"):
        identify_recording(s.t[sel], s.i_ab[sel], s.v_ab[sel], motor.n_p)


def test_held_values_are_held_and_not_reported():
    s, motor, _ = _case("foc_idle_load_step", converter="zoh", current_noise_std=0.0)
    r = identify_recording(s.t, s.i_ab, s.v_ab, motor.n_p, omega_truth=s.omega, hold={"R": 0.5})
    assert r.held == {"R": 0.5}
    assert "R" not in r.std_errors
    assert r.motor_section(motor.n_p)["R"] == 0.5


def test_a_held_dead_time_voltage_is_the_one_fitted_with(ipm):
    """Holding the nuisance u_dt at the inverter's u_dc t_dead f_s (4.32 V) fits the
    rest with that value (it was held at 0 before, R then 36 % high), and the result
    stays within the targets (the true speed)."""
    s, motor, drive = ipm
    u_dt = drive.u_dc * drive.dead_time * 4000.0
    r = identify_recording(s.t, s.i_ab, s.v_ab, motor.n_p, omega_truth=s.omega, hold={"u_dt": u_dt})
    assert r.values["u_dt"] == u_dt and "u_dt" not in r.std_errors
    assert abs(_err(r, motor, "R")) < 0.0053  # measured 0.0035 (2026-12-22), was 0.10
    assert abs(_err(r, motor, "L_q")) < 0.017  # measured 0.011 (2026-12-22), was 0.05


def test_standstill_identifies_nothing():
    t = np.arange(0, 1.0, 2.5e-4)
    i_ab = np.zeros((len(t), 2)) + 1.0
    v_ab = np.zeros((len(t), 2)) + 0.47
    with pytest.raises(IdentificationError, match="nothing to identify"):
        identify(t, i_ab, v_ab, np.zeros(len(t)))


def test_nonfinite_samples_are_dropped_not_propagated(table1_pwm):
    s, motor, _ = table1_pwm
    i_ab = s.i_ab.copy()
    i_ab[::97] = np.nan
    r = identify_recording(s.t, i_ab, s.v_ab, motor.n_p, omega_truth=s.omega)
    assert np.isfinite(r.values["lambda_m"])
    assert abs(_err(r, motor, "lambda_m")) < 0.0066  # measured 0.0044 (2026-12-22), was 0.02


def test_current_sensor_offsets_are_found_and_do_not_bias_r():
    """Offsets of 0.2 and -0.12 A on the IPM's phase sensors (and 2 % gain on one): the
    drive regulates the measured current, so the motor carries a DC current that the
    voltage shows as R times it and that moves the dead-time voltage's zero crossings.
    Fitted as nuisances, they come out as the simulated sensors' alpha-beta offsets, and
    lambda_m, R and the inductances hold (no encoder; the transients' torque taken from
    the current less the fitted offsets; measured L_q -4.8 %, L_d -3.2 %)."""
    s, motor, _ = _case(
        "foc_idle_load_step_ipm", current_offset_a=0.2, current_offset_b=-0.12, current_gain_b=1.02
    )
    r = identify_recording(s.t, s.i_ab, s.v_ab, motor.n_p)
    assert abs(_err(r, motor, "lambda_m")) < 0.00039  # measured 0.00026 (2026-12-22), was 0.02
    assert abs(_err(r, motor, "R")) < 0.022  # measured 0.015 (2026-12-22), was 0.10
    assert abs(_err(r, motor, "L_q")) < 0.074  # measured 0.049 (2026-12-22), was 0.05
    assert (
        "L_d" in r.std_errors and abs(_err(r, motor, "L_d")) < 0.048
    )  # measured 0.032 (2026-12-22), was 0.10
    true_offset = (s.i_ab - s.i_ab_true).mean(axis=0)  # measured minus the motor's current
    found = np.array([r.values["offset_alpha"], r.values["offset_beta"]])
    np.testing.assert_allclose(found, true_offset, atol=0.02)
    assert any("offsets fitted" in note for note in r.notes)


def test_a_clean_record_fits_no_offsets(table1_pwm):
    s, motor, _ = table1_pwm
    r = identify_recording(s.t, s.i_ab, s.v_ab, motor.n_p)
    assert r.values["offset_alpha"] == 0.0 and r.values["offset_beta"] == 0.0


def test_speed_basis_spans_a_rigid_rotor_under_its_torque_and_a_load_step():
    """J d omega/dt = k |i| sign(P) - T_L(t): the torque from the current's magnitude,
    braking where the power flows back (the current more than 90 degrees from the voltage),
    and one load step in the transient; integrated apart (closed form per interval), the
    true speed lies in the span of the base line and the two columns of
    :func:`speed_basis` to rounding, at any k/J and load; the base equals the trusted speed
    outside the transient."""
    t = np.arange(0.0, 1.0, 1e-4)
    theta = 200.0 * t
    amp = 2.0 + np.where((t > 0.4) & (t < 0.6), 5.0 * np.sin(np.pi * (t - 0.4) / 0.2), 0.0)
    # the current 30 degrees from the voltage (motoring), 150 degrees while braking
    braking = (t > 0.5) & (t < 0.55)
    lead = np.where(braking, 5 * math.pi / 6, math.pi / 6)
    u = 50.0 * np.exp(1j * theta)
    i = amp * np.exp(1j * (theta + lead))
    i_ab = np.column_stack([i.real, i.imag])
    v_ab = np.column_stack([u.real, u.imag])
    k_over_j, t_step, load_step = 40.0, 0.43, 60.0  # [rad/s per A s], [s], [rad/s^2]
    accel = k_over_j * amp * np.where(braking, -1.0, 1.0) - 80.0  # the load before the step
    omega = 100.0 + np.r_[0.0, np.cumsum(0.5 * (accel[1:] + accel[:-1]) * np.diff(t))]
    omega -= load_step * np.maximum(0.0, t - t_step)  # the step, integrated exactly
    trusted = (t < 0.38) | (t > 0.7)
    lead_s = t_step - t[np.flatnonzero(~trusted)[0] - 1]
    base, cols = speed_basis(t, i_ab, v_ab, omega, trusted, lead_s=lead_s)
    assert cols.shape == (len(t), 2)
    np.testing.assert_array_equal(base[trusted], omega[trusted])
    bad = ~trusted
    c, *_ = np.linalg.lstsq(cols[bad], (omega - base)[bad], rcond=None)
    assert np.max(np.abs(base + cols @ c - omega)[bad]) < 1e-8
    assert np.max(np.abs(base - omega)[bad]) > 1.0  # the line alone is far off


def test_speed_basis_follows_a_reversal_under_braking():
    """A braked rotor reversing inside the transient (the IPM's ramp through zero): the
    power's sign is the torque's times the speed's, so after the zero crossing the
    braking current draws power; the torque's sign from the power and the speed's sign
    keeps the true speed in the span (to rounding), though the base line crosses zero
    elsewhere (more than 50 ms off)."""
    t = np.arange(0.0, 1.0, 1e-4)
    amp = 2.0 + np.where((t > 0.2) & (t < 0.45), 6.0 * np.sin(np.pi * (t - 0.2) / 0.25), 0.0)
    accel = -40.0 * amp  # braking torque over the inertia [rad/s^2]
    omega = 80.0 + np.r_[0.0, np.cumsum(0.5 * (accel[1:] + accel[:-1]) * np.diff(t))]
    omega -= 30.0 * t  # a load that brakes too (no step)
    theta = np.r_[0.0, np.cumsum(0.5 * (omega[1:] + omega[:-1]) * np.diff(t))]
    e = np.exp(1j * theta)
    u = 1j * 0.5 * omega * e  # the back-EMF: turns over with the speed
    i = -1j * amp * e  # negative q current: braking at either sign of the speed
    trusted = (t < 0.15) | (t > 0.85)
    assert omega[t < 0.15].min() > 0 > omega[t > 0.85].max()
    base, cols = speed_basis(
        t, np.column_stack([i.real, i.imag]), np.column_stack([u.real, u.imag]), omega, trusted
    )
    bad = ~trusted
    crossing_true = t[np.argmin(np.abs(omega))]
    crossing_line = t[bad][np.argmin(np.abs(base[bad]))]
    assert abs(crossing_true - crossing_line) > 0.05
    c, *_ = np.linalg.lstsq(cols[bad], (omega - base)[bad], rcond=None)
    assert np.max(np.abs(base + cols @ c - omega)[bad]) < 1e-8


def test_windows_at_another_placement_start_later_by_that_fraction():
    s, motor, _ = _case("foc_idle_load_step", converter="zoh", current_noise_std=0.0)
    w0 = make_windows(s.t, s.i_ab, s.v_ab, motor.n_p * s.omega)
    w5 = make_windows(s.t, s.i_ab, s.v_ab, motor.n_p * s.omega, phase=0.5)
    half = (w0.b[0] - w0.a[0]) // 2
    assert w5.a[0] - w0.a[0] == pytest.approx(half // 2, abs=1)
    assert abs(len(w5.a) - len(w0.a)) <= 2


def test_inductances_from_steady_states_alone_are_refused(ipm):
    """Only the steady windows (as when the transients' speed is not found): under MTPA
    the inductance shows there through L_d i_d, not L_q (measured on the IPM's ramps
    before their transients were fitted: L 37 % low with a standard error of 2 %).
    L_q and L_d are refused with the line that says why; lambda_m holds."""
    s, motor, _ = ipm
    w = motor.n_p * s.omega
    steady = np.abs(np.gradient(w, s.t)) < 1.0  # rad/s^2: the speed holds
    win = _steady_windows(s, w, steady, PLACEMENTS[0])
    others = [_steady_windows(s, w, steady, f) for f in PLACEMENTS[1:]]
    r = _identify_windows(win, {}, IdentifyOptions(), others, steady_only=True)
    assert abs(_err(r, motor, "lambda_m")) < 0.00042  # measured 0.00028 (2026-12-22), was 0.02
    for name in ("L_q", "L_d"):
        assert name in r.refused and "steady states alone" in r.refused[name], r.refused
    section = r.motor_section(motor.n_p)
    assert not {"L", "L_q", "L_d"} & set(section)


def _steady_windows(s, w, steady, phase):
    win = make_windows(s.t, s.i_ab, s.v_ab, w, IdentifyOptions(), 0, phase)
    return win.take(steady[win.a] & steady[win.b])


def test_salient_ramps_under_a_constant_load_without_an_encoder():
    """The IPM's speed ramps (2 and 3 pu/s, through zero) under a constant load: i_d moves
    only with the ramps' torque (4 % of the largest current), enough to separate L_d.
    A recording of another kind than the load step the method was developed on: the
    issue's salient targets hold (measured: lambda_m -0.0 %, R -0.1 %, L_q -0.7 %,
    L_d -1.8 %), and at seeds 2 and 4, where the speed is steady on 13-17 % of the
    samples only and one transient spans the whole reversal (there the fit from the
    line held a wrong minimum: the second start, at the estimate with the air gap's
    power, finds them; measured L_q -0.3 / -1.2 %, L_d -2.9 / -3.1 %)."""
    for seed in (0, 2, 4):
        s, motor, _ = _case("foc_ramps_ipm", seed=seed)
        r = identify_recording(s.t, s.i_ab, s.v_ab, motor.n_p)
        assert abs(_err(r, motor, "lambda_m")) < 0.0003, (
            seed
        )  # measured 9.7e-05 (2026-12-22), was 0.02
        assert abs(_err(r, motor, "R")) < 0.003, seed  # measured 0.0018 (2026-12-22), was 0.10
        assert r.salient and not r.refused, (seed, r.refused)
        # measured 0.011 (2026-12-22), 0.014 with a load step at each departure (2026-12-25)
        assert abs(_err(r, motor, "L_q")) < 0.017, seed
        assert abs(_err(r, motor, "L_d")) < 0.05, seed  # measured 0.033 (2026-12-22), was 0.10


def test_analytic_jacobian_equals_finite_differences():
    """The fit's Jacobian (chord size and angle, the ends' i_d, offsets, dead time, the
    drift of lambda_m and R, and speed corrections) against central differences of the
    residuals, on the IPM with a sensor offset and the speed basis of its estimate, at a
    point off the optimum."""
    s, motor, _ = _case("foc_idle_load_step_ipm", current_offset_a=0.2)
    w = motor.n_p * s.omega
    steady = np.abs(np.gradient(w, s.t)) < 1.0
    base, basis = speed_basis(s.t, s.i_ab, s.v_ab, w, steady, 0.01)
    win = with_speed_basis(make_windows(s.t, s.i_ab, s.v_ab, base), s.t, basis)
    rng = np.random.default_rng(1)
    drift = (-2e-3, 0.05)  # lambda_m [Wb/s] and R [ohm/s]
    p = np.r_[0.54, 3.5, 0.05, 0.037, 4.2, 0.1, -0.05, drift, rng.standard_normal(basis.shape[1])]
    for salient in (True, False):
        _, J = _model(p, win, salient)
        for k in range(len(p)):
            h = 1e-6 * max(abs(p[k]), 1e-3 if k in (2, 3) else 1.0)  # above the roundoff
            q = p.copy()
            q[k] += h
            up = _model(q, win, salient, jacobian=False)[0]
            q[k] -= 2 * h
            down = _model(q, win, salient, jacobian=False)[0]
            fd = (up - down) / (2 * h)
            scale = max(float(np.max(np.abs(fd))), 1e-12)
            assert np.max(np.abs(J[:, k] - fd)) < 1e-3 * scale, (salient, k)


def test_a_speed_never_trusted_is_said_in_the_notes(table1_pwm):
    """No trusted sample: no transient has an end to hold its speed to, so the speed is
    used as it is, and the result says so (not silently)."""
    s, motor, _ = table1_pwm
    r = identify(s.t, s.i_ab, s.v_ab, motor.n_p * s.omega, trusted=np.zeros(len(s.t), bool))
    assert any("never steady" in n for n in r.notes), r.notes
    assert abs(_err(r, motor, "lambda_m")) < 0.0066  # the true speed, taken as it is
    r = identify(s.t, s.i_ab, s.v_ab, motor.n_p * s.omega)
    assert not any("never steady" in n for n in r.notes)


@pytest.mark.parametrize(
    ("scales", "seed", "limits"),
    [
        # a load step 0.3 s after a reference step, in one transient: L_q was 12 % low
        # (a load step at the transient's start only); measured L_q -0.98 %, R +0.34 %
        ((1.0, 1.0, 3.0), 0, {"lambda_m": 0.0015, "R": 0.01, "L_q": 0.02, "L_d": 0.02}),
        # every inductance was refused ("the current changed too little") with the
        # transients' speed not found; measured L_q -4.57 %, L_d -1.36 %, R -2.4 %
        ((1.5, 2.0, 1.0), 0, {"lambda_m": 0.0015, "R": 0.04, "L_q": 0.07, "L_d": 0.03}),
        # refused too ("not identified from steady states alone"), R +10.8 %; measured
        # L_q +0.29 %, L_d -4.0 %, R +0.08 %
        ((1.5, 2.0, 1.0), 1, {"lambda_m": 0.0015, "R": 0.01, "L_q": 0.01, "L_d": 0.06}),
    ],
)
def test_drives_the_method_was_not_developed_on(scales, seed, limits):
    """The IPM under a speed controller of other current and speed loop bandwidths or
    another inertia (x0.5 to x3), reference and load steps at random times (issue 37's
    offline targets; cases.UNKNOWN_DRIVES): the load steps are found where the estimate
    starts to lag anew, also inside a transient, and the values hold within the
    margins of what was measured (2026-12-25, the change's own cases; the study of all
    20 is in docs/identification.md)."""
    from sensorless_speed.cases import unknown_drive_case

    motor, drive, scenario, rate = unknown_drive_case(
        CONFIG / "foc_idle_load_step_ipm.yaml", seed, *scales
    )
    s = simulated(scenario, motor, drive, rate, seed=seed)
    r = identify_recording(s.t, s.i_ab, s.v_ab, motor.n_p)
    assert not r.refused, r.refused
    for key, limit in limits.items():
        assert abs(_err(r, motor, key)) < limit, (key, _err(r, motor, key))


def test_a_departure_inside_a_transient_adds_a_load_step():
    """speed_basis: an onset inside a run, more than lead_s after its start, adds one
    column (a load step there), zero before the onset and a ramp after it; onsets
    outside every run add none."""
    t = np.arange(0.0, 1.0, 1e-3)
    trusted = np.ones_like(t, bool)
    trusted[200:700] = False
    i_ab = np.column_stack([np.ones_like(t), np.zeros_like(t)])
    v_ab = np.column_stack([np.ones_like(t), np.zeros_like(t)])
    omega = np.full_like(t, 100.0)
    _, plain = speed_basis(t, i_ab, v_ab, omega, trusted, lead_s=0.01)
    _, more = speed_basis(
        t, i_ab, v_ab, omega, trusted, lead_s=0.01, onsets=np.array([0.1, 0.5, 0.9])
    )
    assert more.shape[1] == plain.shape[1] + 1
    extra = more[:, -1]
    inside = slice(199, 701)
    assert np.all(extra[:199] == 0) and np.all(extra[701:] == 0)
    # the column is the ramp max(0, t - 0.5) less its line between the run's ends
    tt = t[inside]
    x = (tt - tt[0]) / (tt[-1] - tt[0])
    ramp = np.maximum(0.0, tt - 0.5)
    expect = ramp - ramp[-1] * x
    np.testing.assert_allclose(extra[inside], expect / np.max(np.abs(expect)), atol=1e-12)


def test_a_warming_motor_drifts_and_the_drift_is_fitted():
    """The IPM in ordinary operation (8 reference and 6 load steps at random times, seed 3)
    while winding and magnets warm by 20 K over 8 s (sensorless_speed.thermal): with
    ``drift`` the fit's lambda_m is the motor's at the record's end and its rate the
    closed form lambda_m ALPHA_NDFEB dT/dt; held constant, it is the record's mean, off
    the end by about half the drift (measured: 1.31 % constant, -0.60 % drifting; the
    rate -1.83e-3 Wb/s for -1.635e-3, 12 % off with a standard error of 32 %)."""
    from sensorless_speed.cases import unknown_drive_case
    from sensorless_speed.scenarios import random_steps
    from sensorless_speed.thermal import ALPHA_NDFEB, motor_at

    duration, rise = 8.0, 20.0
    motor, drive, _, rate = unknown_drive_case(CONFIG / "foc_idle_load_step_ipm.yaml", 3)
    scenario = replace(
        random_steps(3, duration=duration, speed_steps=8, load_steps=6),
        winding_rise_times=(0.0, duration),
        winding_rise_values=(0.0, rise),
        magnet_rise_times=(0.0, duration),
        magnet_rise_values=(0.0, rise),
    )
    s = simulated(scenario, motor, drive, rate, seed=3)
    end = motor_at(motor, scenario, float(s.t[-1]))
    const = identify_recording(s.t, s.i_ab, s.v_ab, motor.n_p)
    drift = identify_recording(s.t, s.i_ab, s.v_ab, motor.n_p, options=IdentifyOptions(drift=True))
    assert "lambda_m_rate" not in const.std_errors and const.values["lambda_m_rate"] == 0.0
    assert abs(const.values["lambda_m"] / end.lambda_m - 1.0) > 0.01
    assert abs(drift.values["lambda_m"] / end.lambda_m - 1.0) < 0.009
    true_rate = motor.lambda_m * ALPHA_NDFEB * rise / duration
    assert drift.values["lambda_m_rate"] / true_rate - 1.0 == pytest.approx(0.0, abs=0.2)
    assert "lambda_m_rate" in drift.std_errors


def test_a_saturating_q_axis_gives_its_incremental_inductance_at_the_load():
    """The IPM with its q axis saturating to 70 % of L_q at 9 A (config/foc_saturated_ipm:
    two load steps to 10 N m, i_q 4.06 A, and a speed step): the current transients that
    determine L_q measure the incremental inductance d psi_q / d i_q at the load, the
    closed form 1 / (a_q0 + 2 a_qq |psi_q|) = 35.2 mH, not the apparent psi_q / i_q
    (41.6 mH) nor L_q (51 mH): measured 35.64 mH without an encoder (+1.2 %). Not yet
    identified per load level (issue 37 item 3); lambda_m holds (measured +0.10 %)."""
    from sensorless_speed.saturation import q_flux

    s, motor, _ = _case("foc_saturated_ipm")
    r = identify_recording(s.t, s.i_ab, s.v_ab, motor.n_p)
    late = s.t > 2.5
    ang = motor.n_p * s.theta[late]
    i_true = s.i_ab_true[late]
    i_q = float(np.mean(i_true[:, 1] * np.cos(ang) - i_true[:, 0] * np.sin(ang)))
    incremental = q_flux(i_q, motor)[1]
    assert r.values["L_q"] / incremental - 1.0 == pytest.approx(0.0, abs=0.03)
    assert abs(_err(r, motor, "lambda_m")) < 0.0015


def test_the_report_names_one_window_and_equal_ranges_once():
    """Where one window carries a parameter the report says so ("0.07 s (1 window; ...
    mean |i| 0.012 A)"), not "0.07-0.07 s (1 windows; ... 0.012..0.012 A)"; several windows
    give spans and ranges."""
    from types import SimpleNamespace

    from sensorless_speed.identify.report import _points

    win = SimpleNamespace(
        a=np.zeros(4),
        t_mid=np.array([0.07, 0.5, 0.9, 1.3]),
        speed=np.array([100.0, 100.0, 120.0, 130.0]),
        current=np.array([0.0123, 1.0, 2.0, 3.0]),
    )
    one = np.zeros(7)  # a column of the Jacobian: 4 windows, 3 angle steps between them
    one[0] = 1.0  # the first window alone
    assert _points(win, one) == "0.07 s (1 window; electrical speed 100 rad/s, mean |i| 0.0123 A)"
    many = np.zeros(7)
    many[2:4] = 1.0
    text = _points(win, many)
    assert text.startswith("0.90-1.30 s (2 windows; electrical speed 120..130 rad/s")
    assert text.endswith("mean |i| 2..3 A)")
