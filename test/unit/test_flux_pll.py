"""The flux observer + PLL baseline against the simulated truth (angle and speed)."""

import cmath
import math
from pathlib import Path

import numpy as np
import pytest
from sensorless_speed.estimators import make_estimator
from sensorless_speed.params import EstimatorParams, MotorParams

from sensorless_speed import tracking


def _run(motor_est, s, gain=20.0):
    est = make_estimator(motor_est, EstimatorParams(method="flux_pll", gain=gain))
    r = est.update(s.t, s.i_ab, s.v_ab)
    i_last = complex(*s.i_ab[-1])
    eta = est._x - motor_est.L * i_last  # the observed magnet flux vector
    true_angle = MotorParams().n_p * s.theta[-1]
    angle_err = abs(cmath.phase(cmath.exp(1j * (cmath.phase(eta) - true_angle))))
    return r, abs(eta), angle_err


def test_flux_pll_tracks_speed_and_rotor_angle(motor, steady_60):
    s = steady_60
    r, radius, angle_err = _run(motor, s)
    tail = s.t > 9.0
    assert np.abs(r.omega_hat[tail] / s.omega[tail] - 1).max() < 1e-4
    assert radius == pytest.approx(motor.lambda_m, rel=1e-3)  # |eta| driven to lambda_m
    assert angle_err < 0.01  # rad: eta points along the magnet


def test_flux_pll_is_sensitive_to_r_regression_guard(motor, steady_60):
    """A regression guard, not a proof: the angle errors with R x0.5 and x1.5 are the
    code's own earlier outputs (0.22 and 1.23 rad, beyond the linear closed form that
    test_angle_error_of_a_voltage_error_along_the_current_closed_form checks for small
    errors).
    What is proved here: the speed stays right (the observed vector still turns at
    omega_e) and either error moves the angle by far more than the true R's."""
    _, _, err_true = _run(motor, steady_60)
    assert err_true < 0.005  # rad
    # the README quotes 0.22 and 1.23 rad for R x0.5 and x1.5 (a regression guard of
    # the claim); either error moves the angle by far more than the true R's
    errs = {}
    for factor, quoted in ((0.5, 0.22), (1.5, 1.23)):
        r, _, errs[factor] = _run(MotorParams(R=motor.R * factor), steady_60)
        assert errs[factor] == pytest.approx(quoted, abs=0.006), factor
        assert errs[factor] > 20 * err_true
        assert abs(r.omega_hat[-1] / steady_60.omega[-1] - 1) < 1e-3
    assert errs[1.5] > 2 * errs[0.5]


def test_flux_pll_streaming_equals_array(motor, short_step):
    _, s = short_step
    p = EstimatorParams(method="flux_pll")
    whole = make_estimator(motor, p).update(s.t, s.i_ab, s.v_ab).omega_hat
    est = make_estimator(motor, p)
    rng = np.random.default_rng(1)
    cuts = np.unique(np.concatenate(([0], rng.integers(0, len(s.t), 200), [len(s.t)])))
    parts = [
        est.update(s.t[a:b], s.i_ab[a:b], s.v_ab[a:b]).omega_hat
        for a, b in zip(cuts[:-1], cuts[1:])
    ]
    np.testing.assert_allclose(np.concatenate(parts), whole, rtol=1e-12, atol=1e-12)


def test_flux_pll_loses_lock_with_l_or_lambda_too_high(motor, steady_60):
    """The README's claim: with L x1.3 or lambda_m x1.3 flux_pll loses lock (its speed
    more than 30 % off); with L x1.2 or lambda_m x1.2 it keeps it within 0.2 % (0.05 %
    and 0.07 %), with L x0.8, lambda_m x0.9 or R x1.5 within 1e-4."""
    from dataclasses import replace

    s = steady_60
    tail = s.t > 8.0
    omega = float(np.mean(s.omega[tail]))
    for name, factor, bound in (
        ("L", 1.3, None),
        ("lambda_m", 1.3, None),
        ("L", 1.2, 2e-3),
        ("lambda_m", 1.2, 2e-3),
        ("L", 0.8, 1e-4),
        ("lambda_m", 0.9, 1e-4),
        ("R", 1.5, 1e-4),
    ):
        m = replace(motor, **{name: getattr(motor, name) * factor})
        r = make_estimator(m, EstimatorParams(method="flux_pll")).update(s.t, s.i_ab, s.v_ab)
        rel = abs(float(np.mean(r.omega_hat[tail])) - omega) / omega
        assert (rel > 0.3) if bound is None else (rel < bound), (name, factor, rel)


@pytest.mark.parametrize(
    ("delta", "eps"),
    [(0.3 - 0.2j, 0.0), (0.0, 0.8 + 0.5j), (-0.15 + 0.25j, -0.4j)],
    ids=["current offset", "voltage offset", "both"],
)
def test_flux_pll_takes_out_sensor_offsets(delta, eps):
    """A motor turning at a constant speed with a load current, written in closed form
    (no simulator): psi_s = L i + lambda_m e^{j theta}, v = R i + d psi_s / dt. The
    current sensor adds delta, the voltage sensor eps: the integrator's input v - R i
    then carries eps - R delta, which the observer's bias must find (closed form),
    and the speed must not wobble at omega_e (without the rejection a standing
    vector of 2 |eps - R delta| / observer_rate beside the flux makes it do so)."""
    m = MotorParams()  # Table 1: R 0.47 ohm, L 3.4 mH, lambda_m 0.4 Wb, n_p 3
    fs, omega = 10_000.0, 120.0  # 360 rad/s electrical: above the learning floor
    t = np.arange(0.0, 3.0, 1.0 / fs)
    th = m.n_p * omega * t
    i_true = 4.0 * np.exp(1j * (th + 1.7))  # a load current, leading the flux
    v = (m.R + 1j * m.n_p * omega * m.L) * i_true + 1j * m.n_p * omega * m.lambda_m * np.exp(
        1j * th
    )
    i_meas, v_meas = i_true + delta, v + eps
    ab = np.column_stack
    est = make_estimator(m, EstimatorParams(method="flux_pll"))
    r = est.update(t, ab([i_meas.real, i_meas.imag]), ab([v_meas.real, v_meas.imag]))
    tail = t > 2.5
    # within 5 mV of the closed form (the offsets: 0.1-0.9 V; what is left is the
    # discretisation's, the same for every offset)
    bias = eps - m.R * delta
    assert abs(est.flux_offset_drift - bias) < 5e-3
    assert np.abs(r.omega_hat[tail] / omega - 1).max() < 2e-4
    d = est.diagnostics()  # reported as it is
    assert complex(d["flux_bias_alpha"], d["flux_bias_beta"]) == est.flux_offset_drift


@pytest.mark.parametrize(("omega_e", "du"), [(60.0, 0.3), (120.0, 0.5), (180.0, 0.5)])
def test_angle_error_of_a_voltage_error_along_the_current_closed_form(omega_e, du):
    """A motor turning at a constant speed with a q-axis current, in closed form (no
    simulator), whose recorded voltage carries an error du along the current (as dead
    time or a wrong R make it). In the rotor frame the observer's flux error obeys
    e_d' = omega_e e_q - gamma e_d, e_q' = du - omega_e e_d, so in steady state
    e_d = du / omega_e and e_q = gamma du / omega_e^2 (tracking.flux_step's docstring):
    |eta| is lambda_m (1 + du / (lambda_m omega_e)) and its angle is off by
    atan(gamma du / (lambda_m omega_e^2)), gamma = min(observer_rate, omega_e /
    OBSERVER_RADIANS): limited at 60 and 120 rad/s electrical (with gamma =
    observer_rate the angle at 60 would be 0.10 rad, here 0.037), not at 180. Below
    200 rad/s electrical, where the DC rejection does not learn. Within 6 % (the
    linearisation's, second order in du); the speed stays exact."""

    m = MotorParams()  # Table 1: R 0.47 ohm, L 3.4 mH, lambda_m 0.4 Wb, n_p 3
    fs = 10_000.0
    t = np.arange(0.0, 4.0, 1.0 / fs)
    th = omega_e * t
    i = 3.0 * np.exp(1j * (th + np.pi / 2))
    v = (m.R + 1j * omega_e * m.L) * i + 1j * omega_e * m.lambda_m * np.exp(1j * th)
    v = v + du * np.exp(1j * (th + np.pi / 2))
    ab = np.column_stack
    p = EstimatorParams(method="flux_pll")
    est = make_estimator(m, p)
    r = est.update(t, ab([i.real, i.imag]), ab([v.real, v.imag]))
    eta = est._x - m.L * i[-1]
    gamma = min(p.observer_rate, omega_e / tracking.OBSERVER_RADIANS)
    angle = cmath.phase(eta * cmath.exp(-1j * th[-1]))
    assert angle == pytest.approx(np.arctan(gamma * du / (m.lambda_m * omega_e**2)), rel=0.06)
    assert abs(eta) / m.lambda_m - 1 == pytest.approx(du / (m.lambda_m * omega_e), rel=0.1)
    assert abs(r.omega_hat[-1] * m.n_p / omega_e - 1) < 1e-9


def test_flux_pll_holds_a_reversal_given_the_dead_time_voltage():
    """The Table 1 motor reversing through zero (20 -> -20 rad/s in 1 s, 0.2 N m) under
    FOC with PWM and 2 us dead time: a case the compensation was not developed on (that
    was the IPM's 3-pu/s ramp). The inverter's voltage error, u_dc t_dead f_s = 1.2 V,
    drives the flux integrator while the back-EMF is near zero: without it flux_pll
    loses the rotor in the crossing (over 100 %) and finds it again after (0.39 %),
    given it (``estimator.dead_time_voltage``, which motor_identify estimates) it holds
    the crossing within 7.0 % of the 2-rad/s floor (5.7 % before the PLL's bandwidth
    rose with the acceleration) and ends within 0.45 % (seed 3; bounds with margin)."""
    from records import simulated
    from sensorless_speed.cases import foc_case
    from sensorless_speed.metrics import window_errors

    config = Path(__file__).resolve().parents[2] / "config" / "foc_reversal.yaml"
    sc, drive, m, plant, rate, _ = foc_case(config, {"converter": "pwm", "dead_time": 2e-6})
    s = simulated(sc, plant, drive, sample_rate=rate, seed=3)
    u_dt = drive.u_dc * drive.dead_time * rate
    assert u_dt == pytest.approx(1.2)
    windows = (("ramp", 1.2, 2.0), ("after", 2.2, None))

    def errors(u):
        p = EstimatorParams(method="flux_pll", dead_time_voltage=u)
        r = make_estimator(m, p).update(s.t, s.i_ab, s.v_ab)
        return window_errors(s.t, r.omega_hat, s.omega, windows, 2.0)

    without, given = errors(0.0), errors(u_dt)
    assert without["ramp"] > 0.5 and without["after"] < 0.01
    assert given["ramp"] < 0.1
    assert given["after"] < 0.01


def test_flux_pll_through_zero_on_the_ipm_ramps_given_the_dead_time_voltage():
    """The README's numbers for foc_ramps_ipm (3 pu/s through zero, PWM, 2 us dead
    time at 4 kHz on 540 V): 31 % without the dead-time voltage, within the issue's
    1 % given u_dc t_dead f_s = 4.32 V (0.43 %; 1.77 % before the PLL's bandwidth rose
    with the acceleration). The case it was developed on: the reversal above and
    test_pll_lags_a_constant_acceleration_by_pll_angle are the held-out ones."""
    from records import simulated
    from sensorless_speed.cases import CASE_WINDOWS, cases
    from sensorless_speed.metrics import window_errors

    sc, drive, m, plant, rate, seed = cases(Path(__file__).resolve().parents[2] / "config")[
        "foc_ramps_ipm"
    ]
    s = simulated(sc, plant, drive, sample_rate=rate, seed=seed)
    windows, floor = CASE_WINDOWS["foc_ramps_ipm"]
    u_dt = drive.u_dc * drive.dead_time * rate

    def crossing(u):
        p = EstimatorParams(method="flux_pll", dead_time_voltage=u)
        r = make_estimator(m, p).update(s.t, s.i_ab, s.v_ab)
        return window_errors(s.t, r.omega_hat, s.omega, windows, floor)["ramp 3 pu/s through 0"]

    # a regression guard: 0.335 is this code's own earlier output without u_dt (no
    # flux observer holds the crossing without it, docs/tracking.md; 0.307 before the
    # observer's correction became the gradient step, which moves salient motors only);
    # given it, the 1 % is the claim
    assert crossing(0.0) == pytest.approx(0.335, abs=0.02)
    assert crossing(u_dt) < 0.01


def test_flux_pll_speed_law_bandwidth_from_the_noise_and_gain_fixes_it(motor, short_step):
    """Without a gain the speed law's bandwidth comes from the PLL frequency's measured
    noise: more sensor noise, a lower bandwidth, and the output nearer the truth than
    the PLL's frequency (measured, last 4 s: 0.64x at 0.02 A, 0.65x at 0.1 A: the PLL's
    frequency is coloured noise, which its second differences under-measure, so the
    tube the output is held in stays narrow); an explicit gain fixes the bandwidth."""
    _, s = short_step
    tail = s.t > s.t[-1] - 4.0
    bandwidth = {}
    for sigma in (0.02, 0.1):
        rng = np.random.default_rng(11)
        i_ab = s.i_ab + sigma * rng.standard_normal(s.i_ab.shape)  # a current sensor's noise
        v_ab = s.v_ab + 5.0 * sigma * rng.standard_normal(s.v_ab.shape)
        est = make_estimator(motor, EstimatorParams(method="flux_pll"))
        b = est.update(s.t, i_ab, v_ab)
        d = est.diagnostics()
        bandwidth[sigma] = d["bandwidth"]
        assert d["pll_bandwidth"] >= 50.0
        assert d["bandwidth"] <= d["pll_bandwidth"] + 1e-9
        err_out = np.sqrt(np.mean((b.omega_hat[tail] - s.omega[tail]) ** 2))
        err_pll = np.sqrt(np.mean((b.psi[tail] - s.omega[tail]) ** 2))
        assert err_out < 0.8 * err_pll, sigma
    assert bandwidth[0.1] < 0.5 * bandwidth[0.02]
    fixed = make_estimator(motor, EstimatorParams(method="flux_pll", gain=30.0))
    fixed.update(s.t, i_ab, v_ab)
    assert fixed.diagnostics()["bandwidth"] == 30.0


@pytest.mark.parametrize(
    ("accel", "omega0", "rule"),
    [
        (940.0, -100.0, "acceleration"),  # the IPM ramp's, through zero
        (3.0e4, -6000.0, "acceleration"),  # a robot joint's load transient
        (40.0, 600.0, "speed"),  # BW_FRACTION |omega_e| is the larger
    ],
)
def test_pll_lags_a_constant_acceleration_by_pll_angle(accel, omega0, rule):
    """The PLL (frequency-assisted, type 2) on a flux turning at a constant
    acceleration a lags it by a / (3 w_n^2) in steady state (closed form: theta' =
    omega gives w = omega - 2 w_n e, w' = a gives e = a / (3 w_n^2)); the automatic
    w_n = sqrt(|a| / PLL_ANGLE) makes that PLL_ANGLE / 3, whatever a, unless the
    speed's rule BW_FRACTION |omega_e| asks for more. An integration independent of
    the estimator: exact angles fed to tracking.pll_step."""
    dt = 1.0 / 20000.0
    w_true, th_true = omega0, 0.3
    th, wp = th_true, w_true
    e0 = (math.cos(th_true), math.sin(th_true))
    for _ in range(8000):  # 0.4 s: >= 20 time constants of the slowest w_n here
        th_true += w_true * dt + 0.5 * accel * dt * dt
        w_true += accel * dt
        er, ei = math.cos(th_true), math.sin(th_true)
        w_n = tracking.pll_bandwidth(0.0, wp, accel)  # as flux_pll_step resolves it
        predicted = th + wp * dt  # the loop's angle for this sample, before its error
        rate, th, wp = tracking.pll_step(th, wp, er, ei, 1.0, e0[0], e0[1], dt, w_n)
        e0 = (er, ei)
    w_n = tracking.pll_bandwidth(0.0, wp, accel)
    # the loop's error: the flux's angle against the one it predicted for the sample
    # (th, the angle at the sample, is that corrected by 2 w_n e dt)
    lag = math.remainder(th_true - predicted, 2 * math.pi)
    corrected = math.remainder(th_true - th, 2 * math.pi)
    assert corrected == pytest.approx(lag * (1.0 - 2.0 * w_n * dt), rel=1e-6)
    tol = max(0.02, w_n * dt)  # the forward-Euler loop: its error grows with w_n dt
    assert lag == pytest.approx(accel / (3.0 * w_n**2), rel=tol)
    if rule == "acceleration":
        assert lag == pytest.approx(tracking.PLL_ANGLE / 3.0, rel=tol)
    else:
        assert w_n == pytest.approx(tracking.BW_FRACTION * abs(wp))
        assert lag < 0.5 * tracking.PLL_ANGLE / 3.0
    assert rate == pytest.approx(w_true, rel=1e-3)
    # no acceleration (or a NaN one): the speed's rule
    assert tracking.pll_bandwidth(0.0, 40.0, 0.0) == tracking.PLL_MIN
    assert tracking.pll_bandwidth(0.0, 400.0, math.nan) == tracking.BW_FRACTION * 400.0
    assert tracking.pll_bandwidth(75.0, 400.0, 1e6) == 75.0  # an explicit w_n


@pytest.mark.parametrize(
    ("config", "seed"), [("foc_idle_load_step_ipm", 0), ("foc_robot_joint", 7)]
)
def test_dead_time_compensation_fades_out_at_idle(monkeypatch, config, seed):
    """Given the dead-time voltage, flux_pll takes u_dt s(i) out of the voltage; at idle
    the current is within its noise, its phases' signs are the noise's, and the
    compensation made the idle window noisier than none at all (the IPM 0.13 % for
    0.05 %). tracking.DEAD_TIME_FADE fades it in as |i| rises through 0.5-1.5 noise
    RMS: measured 0.05 % for 0.13 % on the IPM (seed 0, the case it was chosen on) and
    0.103 % for 0.126 % on the robot-joint motor at seed 7 (held out). The float path
    with and without the fade, the same samples."""
    from records import simulated
    from sensorless_speed.cases import CASE_WINDOWS, foc_case
    from sensorless_speed.metrics import window_errors

    root = Path(__file__).resolve().parents[2]
    sc, drive, m, plant, rate, _ = foc_case(root / "config" / f"{config}.yaml", {})
    s = simulated(sc, plant, drive, sample_rate=rate, seed=seed)
    u_dt = drive.u_dc * drive.dead_time * rate
    windows, floor = CASE_WINDOWS[config]

    def idle(fade):
        for holder in tracking.holders("DEAD_TIME_FADE"):
            monkeypatch.setattr(holder, "DEAD_TIME_FADE", fade)
        est = make_estimator(m, EstimatorParams(method="flux_pll", dead_time_voltage=u_dt))
        est.kernel = False  # the compiled kernel has the module's constants frozen in
        b = est.update(s.t, s.i_ab, s.v_ab)
        return window_errors(s.t, b.omega_hat, s.omega, windows, floor)["idle"]

    faded, unfaded = idle(tracking.DEAD_TIME_FADE), idle((-2.0, -1.0))
    assert faded < 0.9 * unfaded
    assert faded < 0.002


@pytest.mark.parametrize(
    ("omega_e", "i_s"), [(94.25, 144.0), (188.5, 144.0), (94.25, 72.0), (188.5, 240.0)]
)
def test_the_observer_keeps_its_modes_under_saliency_and_load(omega_e, i_s):
    """The traction IPMSM (Brosch et al. 2021; config/foc_traction.yaml) at 0.1 and 0.2 pu
    with its current on MTPA, in closed form (no simulator): its active-flux slope
    p = (L_d - L_q) i_q / lambda_a is -0.55 to -0.81 here, where a correction along eta
    alone is unstable (det omega_e (omega_e + gamma p) < 0; the angle slid to 90
    degrees). The observer starts from x = L_q i + lambda_m (a flux error of
    (L_q - L_d) i_d); its angle error must decay at the slowest mode of the gradient
    step, (gamma - sqrt(gamma^2 - 4 omega_e^2)) / 2 whatever p (flux_step's docstring):
    measured within 4 % (36.5-37.0 /s for 36.0 at 0.1 pu, 82.7-82.8 for 85.8 at 0.2 pu;
    the discretisation's), fitted from two to four time constants of the slow mode,
    and left below 1e-4 rad. No DC learning (offset_tau 0.01 s: above 2000 rad/s)."""
    m = MotorParams(R=0.018, L_d=0.37e-3, L_q=1.2e-3, lambda_m=0.066, n_p=3)
    a = m.lambda_m / (4.0 * (m.L_q - m.L_d))
    i_d = a - math.sqrt(a * a + 0.5 * i_s * i_s)  # MTPA
    i_q = math.sqrt(i_s * i_s - i_d * i_d)
    fs = 10_000.0
    t = np.arange(0.0, 0.4, 1.0 / fs)
    rot = np.exp(1j * omega_e * t)
    psi = m.L_d * i_d + m.lambda_m + 1j * m.L_q * i_q
    i = complex(i_d, i_q) * rot
    v = (m.R * complex(i_d, i_q) + 1j * omega_e * psi) * rot
    p = EstimatorParams(method="flux_pll", offset_tau=0.01)
    est = make_estimator(m, p)
    ab = np.column_stack
    times, angle = [], []
    for k in range(0, len(t), 10):
        sl = slice(k, k + 10)
        est.update(t[sl], ab([i[sl].real, i[sl].imag]), ab([v[sl].real, v[sl].imag]))
        times.append(t[k + 9])
        angle.append(cmath.phase((est._x - m.L * i[k + 9]) / rot[k + 9]))
    times, angle = np.array(times), np.abs(angle)
    gamma = min(p.observer_rate, omega_e / tracking.OBSERVER_RADIANS)
    root = math.sqrt(gamma * gamma - 4.0 * omega_e * omega_e)
    slow = 0.5 * (gamma - root)
    sel = (times > 2.0 / slow) & (times < 4.0 / slow)
    rate = -np.polyfit(times[sel], np.log(angle[sel]), 1)[0]
    assert rate == pytest.approx(slow, rel=0.04)
    assert angle[-1] < 1e-4
    assert angle.max() > 0.28  # the start was far off: (L_q - L_d) i_d across the flux
