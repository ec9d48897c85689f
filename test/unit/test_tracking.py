"""The tracking estimators (issue 20) against closed forms and on cases the defaults
were not tuned on: one default configuration (no ``estimator.gain``) throughout.

Tuned on (tools/compare windows): the salient IPM's ramps, the robot-joint motor at
seed 0, the IPM with +0.2/-0.12 A offsets. Held out here: other seeds, other offsets
and mismatch signs, the Table 1 motor's ramp at another rate and load, synthetic
signals with closed-form answers.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from records import simulated
from sensorless_speed.cases import CASE_WINDOWS, foc_case
from sensorless_speed.estimators import make_estimator
from sensorless_speed.methods import names
from sensorless_speed.metrics import window_errors
from sensorless_speed.motors import TABLE_1, TABLE_1_FOC
from sensorless_speed.params import EstimatorParams
from sensorless_speed.scenarios import foc_ramp_load

from sensorless_speed import tracking

CONFIG = Path(__file__).resolve().parents[2] / "config"
TRACKING = names(kernel_step="frequency")


def _rotating(n, fs, omega_e, accel_e=0.0, amp=3.0, noise=0.0, offset=0j, seed=0):
    """A current vector turning at omega_e + accel_e t [rad/s electrical], with an
    offset and white noise; the voltage leads it by 90 degrees, 10x larger."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs
    th = omega_e * t + 0.5 * accel_e * t * t
    z = amp * np.exp(1j * th)
    i = z + offset + noise * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    v = 10j * z + noise * 10 * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    return t, np.column_stack((i.real, i.imag)), np.column_stack((v.real, v.imag))


@pytest.mark.parametrize("method", TRACKING)
def test_type_2_no_lag_on_a_constant_acceleration(method):
    """A fixed gain of 20/s: a first-order law would lag by a / k = 0.5 rad/s; type 2 does not."""
    fs, n_p, accel = 2000.0, 3, 10.0  # mechanical rad/s^2
    t, i, v = _rotating(8 * 2000, fs, n_p * 30.0, n_p * accel, noise=0.002)
    est = make_estimator(TABLE_1, EstimatorParams(method=method, gain=20.0))
    b = est.update(t, i, v)
    omega = 30.0 + accel * t
    tail = t > 6.0
    assert est.bandwidth == 20.0
    lag = float(np.mean(omega[tail] - b.omega_hat[tail]))
    assert abs(lag) < 0.01 * accel / 20.0  # 1 % of the first-order lag


@pytest.mark.parametrize("method", TRACKING)
def test_offset_estimate_and_no_offset_in_the_speed(method):
    """A standing offset vector (0.3 - 0.2j A) under a 3-A current turning at 300 rad/s
    electrical (above the 200 rad/s where offsets are learnt): the reported current
    offset is the offset, the speed unaffected."""
    fs = 4000.0
    t, i, v = _rotating(4 * 4000, fs, 300.0, noise=0.01, offset=0.3 - 0.2j, seed=4)
    est = make_estimator(TABLE_1, EstimatorParams(method=method))
    b = est.update(t, i, v)
    off = est.offsets
    assert off[0] == pytest.approx(0.3, abs=0.02) and off[1] == pytest.approx(-0.2, abs=0.02)
    assert abs(off[2]) < 0.05 and abs(off[3]) < 0.05  # the voltage has none
    tail = t > 2.0
    assert np.max(np.abs(b.omega_hat[tail] - 100.0)) < 0.005 * 100.0


@pytest.mark.parametrize("method", TRACKING)
@pytest.mark.parametrize("omega_e", [2000.0, -1500.0])
def test_offset_relearnt_over_twenty_electrical_radians(method, omega_e):
    """An offset that appears at 0.5 s under a current turning fast (20 kHz): the
    estimate follows the closed form of the module docstring, the error decaying as
    exp(-(0.8 -+ 0.4j) t / tau) with tau = OFFSET_RADIANS / |omega_e| (10 and 13 ms,
    not offset_tau = 0.1 s); measured within 1.9 % of the offset."""
    fs, delta, k0, step = 20000.0, 0.2 - 0.1j, 10000, 20
    n = k0 + int(0.1 * fs)
    t, i, v = _rotating(n, fs, omega_e, noise=0.001, seed=8)
    i[k0:] += (delta.real, delta.imag)
    est = make_estimator(TABLE_1, EstimatorParams(method=method))
    est.update(t[:k0], i[:k0], v[:k0])
    assert abs(complex(*est.offsets[:2])) < 0.01
    tau = tracking.OFFSET_RADIANS / abs(omega_e)
    rate = (0.8 - 0.4j * np.sign(omega_e)) / tau
    dev = []
    for k in range(k0, n, step):
        b = est.update(t[k : k + step], i[k : k + step], v[k : k + step])
        expected = delta * (1.0 - np.exp(-rate * (t[k + step - 1] - t[k0])))
        dev.append(abs(complex(*est.offsets[:2]) - expected))
    assert max(dev) < 0.04 * abs(delta)
    assert abs(b.omega_hat[-1] - omega_e / TABLE_1.n_p) < 1e-3 * abs(omega_e) / TABLE_1.n_p


@pytest.mark.parametrize("method", TRACKING)
def test_start_up_within_one_percent_in_a_time_set_by_the_bandwidth(method):
    """From omega0 = 0 to a 100 rad/s signal: within 1 % after 8 / (BW_FRACTION omega_e)
    (measured: 6.2 / (BW_FRACTION omega_e))."""
    fs, n_p, w = 4000.0, 3, 100.0
    t, i, v = _rotating(4000, fs, n_p * w, noise=0.01, seed=5)
    b = make_estimator(TABLE_1, EstimatorParams(method=method)).update(t, i, v)
    t_settle = 8.0 / (tracking.BW_FRACTION * n_p * w)  # 0.107 s
    sel = t > t_settle
    assert np.max(np.abs(b.omega_hat[sel] - w)) < 0.01 * w


def _case(name, seed=None, **overrides):
    cfg, windows, floor = {
        "ipm": ("foc_idle_load_step_ipm", CASE_WINDOWS["foc_idle_load_step_ipm"][0], 0.0),
        "robot": ("foc_robot_joint", *CASE_WINDOWS["foc_robot_joint"]),
        "ramps": ("foc_ramps_ipm", *CASE_WINDOWS["foc_ramps_ipm"]),
        "table1": ("foc_idle_load_step", CASE_WINDOWS["foc_idle_load_step"][0], 0.0),
    }[name]
    sc, drive, motor, plant, fs, s0 = foc_case(CONFIG / f"{cfg}.yaml", overrides)
    s = simulated(sc, plant, drive, sample_rate=fs, seed=s0 if seed is None else seed)
    return s, motor, windows, floor


#: What these cases measured (2026-12-22, this code, ``_window_errors`` and
#: ``_period_mean_errors`` below): (case, method, window) -> the largest relative error.
#: The tests assert MARGIN times these (a 1.5x regression fails); the docstrings say
#: what a drive needs of them.
MEASURED = {
    ("robot", "frequency", "idle"): 0.000563,
    ("robot", "frequency", "load recovery"): 0.00203,
    ("robot", "frequency", "speed step recovery"): 0.000683,
    ("robot", "frequency", "steady"): 0.000439,
    ("robot", "frequency", "final"): 3.66e-05,
    ("robot_offsets", "frequency", "idle"): 0.00283,
    ("robot_offsets", "frequency", "load recovery"): 0.00637,
    ("robot_offsets", "frequency", "speed step recovery"): 0.00168,
    ("robot_offsets", "frequency", "steady"): 0.00145,
    ("robot_offsets_mean", "frequency", "idle"): 0.00206,
    ("robot_offsets_mean", "frequency", "load recovery"): 0.0042,
    ("robot_offsets_mean", "frequency", "speed step recovery"): 0.000941,
    ("robot_offsets_mean", "frequency", "steady"): 0.000524,
    ("table1_mean", "frequency", "idle"): 0.00239,
    ("table1_mean", "frequency", "after load step"): 0.00035,
    ("table1_mean", "frequency", "after speed step"): 0.000343,
    ("table1", "frequency", "idle"): 0.00421,
    ("table1", "frequency", "after load step"): 0.00343,
    ("table1", "frequency", "after speed step"): 0.00173,
    ("robot", "frequency_rls", "idle"): 0.000367,
    ("robot", "frequency_rls", "load recovery"): 0.00202,
    ("robot", "frequency_rls", "speed step recovery"): 0.0011,
    ("robot", "frequency_rls", "steady"): 0.000311,
    ("robot", "frequency_rls", "final"): 3.71e-05,
    ("robot_offsets", "frequency_rls", "idle"): 0.00283,
    ("robot_offsets", "frequency_rls", "load recovery"): 0.00637,
    ("robot_offsets", "frequency_rls", "speed step recovery"): 0.00217,
    ("robot_offsets", "frequency_rls", "steady"): 0.00133,
    ("robot_offsets_mean", "frequency_rls", "idle"): 0.002,
    ("robot_offsets_mean", "frequency_rls", "load recovery"): 0.0042,
    ("robot_offsets_mean", "frequency_rls", "speed step recovery"): 0.00143,
    ("robot_offsets_mean", "frequency_rls", "steady"): 0.000308,
    ("table1_mean", "frequency_rls", "idle"): 0.0014,
    ("table1_mean", "frequency_rls", "after load step"): 0.000285,
    ("table1_mean", "frequency_rls", "after speed step"): 0.000319,
    ("table1", "frequency_rls", "idle"): 0.00323,
    ("table1", "frequency_rls", "after load step"): 0.00334,
    ("table1", "frequency_rls", "after speed step"): 0.00174,
}
MARGIN = 1.5


def _bound(case: str, method: str, window: str) -> float:
    return MARGIN * MEASURED[(case, method, window)]


@pytest.fixture(scope="module")
def robot():
    """The robot-joint motor at seed 7 (the windows table is seed 0)."""
    return _case("robot", seed=7)


@pytest.fixture(scope="module")
def robot_offsets():
    """The robot-joint motor, seed 7, phase offsets -0.4/+0.5 A (1 % of +-50 A), gain 1.02."""
    return _case("robot", seed=7, current_offset_a=-0.4, current_offset_b=0.5, current_gain_b=1.02)


def _window_errors(case, method):
    s, motor, windows, floor = case
    b = make_estimator(motor, EstimatorParams(method=method)).update(s.t, s.i_ab, s.v_ab)
    return b, window_errors(s.t, b.omega_hat, s.omega, windows, floor)


@pytest.mark.parametrize("method", TRACKING)
def test_robot_joint_motor_default_configuration(method, robot):
    s = robot[0]
    b, err = _window_errors(robot, method)
    # the drive's needs: 1 % at idle and in the load recovery, 0.1 % steady
    for window in ("idle", "load recovery", "speed step recovery", "steady"):
        assert err[window] < _bound("robot", method, window), (window, err[window])
    last = s.t > s.t[-1] - 0.1
    final = abs(np.mean(b.omega_hat[last] - s.omega[last])) / np.mean(s.omega[last])
    assert final < _bound("robot", method, "final"), final


@pytest.mark.parametrize("method", TRACKING)
def test_robot_joint_motor_with_sensor_offsets(method, robot_offsets):
    """Measured: 0.28 % idle, 0.64 % in the load recovery (0.92 % with a 0.1-s offset
    mean instead of 20 electrical radians), 0.13-0.15 % steady (the issue's target there
    was 0.1 %: not met; the truth ripples by +-0.12 %); asserted at MARGIN x MEASURED."""
    _, err = _window_errors(robot_offsets, method)
    for window in ("idle", "load recovery", "speed step recovery", "steady"):
        assert err[window] < _bound("robot_offsets", method, window), (window, err[window])


def _period_mean_errors(case, b):
    """The windows' errors against the truth's mean over one electrical period."""
    s, motor, windows, floor = case
    return window_errors(s.t, b.omega_hat, s.omega, windows, floor, motor.n_p)


@pytest.mark.parametrize("method", TRACKING)
def test_robot_offsets_against_the_speed_a_drive_means(method, robot_offsets):
    """The offset current's torque ripple swings the light rotor at the electrical
    frequency (+-0.12 % steady, +-0.30 % under load); against the truth's mean over one
    electrical period the held-out robot case is within the issue's 0.5 % in the load
    recovery (measured 0.42 %; 0.64 % against the instantaneous truth) and within
    0.052 % (frequency), 0.031 % (rls) in steady state (0.15 / 0.13 % instantaneous)."""
    b, err = _window_errors(robot_offsets, method)
    mean = _period_mean_errors(robot_offsets, b)
    for window in ("idle", "load recovery", "speed step recovery", "steady"):
        assert mean[window] < _bound("robot_offsets_mean", method, window), window
    assert mean["steady"] < 0.6 * err["steady"]  # the ripple is the truth's


@pytest.mark.parametrize("method", TRACKING)
def test_table_1_pwm_steady_state_against_the_speed_a_drive_means(method):
    """The Table 1 motor under FOC with PWM and 2 us dead time, seed 11 (the windows
    table is seed 0): 0.34 % and 0.17 % off the instantaneous truth after the load and
    the speed step, whose rotor swings by +-0.34 % and +-0.16 % (dead time at the
    electrical frequency's harmonics); within the issue's 0.05 % of the truth's mean over
    one electrical period (measured 0.028-0.035 %)."""
    case = _case("table1", seed=11, converter="pwm", dead_time=2e-6)
    b, err = _window_errors(case, method)
    mean = _period_mean_errors(case, b)
    for window in ("after load step", "after speed step"):
        assert mean[window] < _bound("table1_mean", method, window), window
        assert err[window] < _bound("table1", method, window), window
        assert mean[window] < 0.5 * err[window]


@pytest.fixture(scope="module")
def table1_offsets():
    """The Table 1 motor under FOC with PWM and 2 us dead time, seed 5, phase offsets
    -0.15/+0.08 A and a 2 % high phase b (the windows table has +0.1/+0.15 A, 2 % low,
    seed 0). At idle (20 rad/s, 60 rad/s electrical) the offset current's torque swings
    the rotor by about +-10 % at the electrical frequency."""
    return _case(
        "table1",
        seed=5,
        converter="pwm",
        dead_time=2e-6,
        current_offset_a=-0.15,
        current_offset_b=0.08,
        current_gain_b=1.02,
    )


@pytest.mark.parametrize("method", TRACKING)
def test_table_1_offsets_at_low_speed_against_the_speed_a_drive_means(
    method, table1_offsets, monkeypatch
):
    """Against the rotor's mean over one electrical period, within the issue's 1 % at
    idle and 0.5 % after the load and the speed step (measured 0.11 / 0.04 / 0.04 %,
    frequency_rls 0.21 / 0.05 / 0.04 %); the canceller of the rates' ripple at omega_e
    is what holds it: on the float path without it (RIPPLE_WIDTH 0) 2.8 / 2.3 / 0.9 %.
    The reported rate_ripple at the end of the idle is the ripple at omega_e of the
    measured voltage vector's own rotation rate (its unwrapped angle differentiated,
    over the idle's last 0.25 s): within 15 % (measured 0.78 for 0.79 rad/s; the rotor's
    own swing is 1.58 rad/s)."""
    s, motor, windows, floor = table1_offsets
    est = make_estimator(motor, EstimatorParams(method=method))
    n = int(np.searchsorted(s.t, 1.0))  # the idle, then the rest: one stream
    first = est.update(s.t[:n], s.i_ab[:n], s.v_ab[:n]).omega_hat
    sel = slice(int(np.searchsorted(s.t, 0.75)), n)
    dt = s.t[1] - s.t[0]
    th = np.cumsum(s.omega) * dt * motor.n_p
    rate = np.gradient(np.unwrap(np.angle(s.v_ab[:, 0] + 1j * s.v_ab[:, 1])), dt) / motor.n_p
    rate = np.convolve(rate, np.ones(40) / 40, mode="same")  # 10 ms: the PWM's noise out
    amp = 2 * abs(np.mean((rate[sel] - np.mean(rate[sel])) * np.exp(-1j * th[sel])))
    assert amp > 0.02 * np.mean(s.omega[sel])  # the signals do swing
    assert est.diagnostics()["rate_ripple"] == pytest.approx(amp, rel=0.15)
    w_hat = np.concatenate((first, est.update(s.t[n:], s.i_ab[n:], s.v_ab[n:]).omega_hat))
    mean = window_errors(s.t, w_hat, s.omega, windows, floor, motor.n_p)
    assert mean["idle"] < 0.01
    assert mean["after load step"] < 0.005
    assert mean["after speed step"] < 0.005
    for holder in tracking.holders("RIPPLE_WIDTH"):
        monkeypatch.setattr(holder, "RIPPLE_WIDTH", 0.0)
    off = make_estimator(motor, EstimatorParams(method=method))
    off.kernel = False
    w = off.update(s.t, s.i_ab, s.v_ab).omega_hat
    without = window_errors(s.t, w, s.omega, windows, floor, motor.n_p)
    assert without["idle"] > 2.0 * mean["idle"] and without["idle"] > 0.01


def test_ripple_canceller_closed_form():
    """tracking.ripple_step on a ramp 20 + 5 t rad/s carrying 2 cos(omega_e t + 0.7)
    [rad/s], the fast law's prediction the ramp itself, 4 kHz:

    - at 70 rad/s electrical (blend 1) the phasor c converges to 2 e^{0.7j} as
      exp(-g k / 2), g = RIPPLE_WIDTH omega_e dt (within 30 % of that envelope), and the
      rate comes out as the ramp (to 1e-6 after 2 s);
    - at 50 and at 200 rad/s electrical (blend 0.5, the band's edges) c still
      converges, and half the ripple stays;
    - at 30 and at 300 rad/s electrical (outside 40-240) the rate passes as it is and
      c stays 0; a ramp without ripple leaves c exactly 0 (no gain at DC, no lag)."""
    h, phi, amp = 1 / 4000, 0.7, 2.0

    def run(w_e, a, n=8000):
        cb = (0.0, 1e6, 0.0, 0.0, 0.0)  # the comb long settled
        t = np.arange(n) * h
        line = 20.0 + 5.0 * t
        z = line + a * np.cos(w_e * t + phi)
        out, c = np.zeros(n), np.zeros(n, complex)
        for k in range(n):
            out[k], cb = tracking.ripple_step(cb, z[k], h, w_e, line[k], True, True)
            c[k] = complex(cb[3], cb[4])
        return z, line, out, c

    target = amp * np.exp(1j * phi)
    z, line, out, c = run(70.0, amp)
    g = tracking.RIPPLE_WIDTH * 70.0 * h
    for k in (500, 1000, 2000):
        assert abs(c[k - 1] - target) / amp == pytest.approx(np.exp(-0.5 * g * k), rel=0.3)
    assert np.max(np.abs(out[-1000:] - line[-1000:])) < 1e-6
    for w_e in (50.0, 200.0):
        z, line, out, c = run(w_e, amp)
        assert abs(c[-1] - target) < 1e-3
        assert np.max(np.abs(out[-1000:] - line[-1000:])) == pytest.approx(0.5 * amp, rel=1e-3)
    for w_e in (30.0, 300.0):
        z, line, out, c = run(w_e, amp)
        np.testing.assert_array_equal(out, z)
        assert not np.any(c)
    z, line, out, c = run(70.0, 0.0)
    np.testing.assert_array_equal(out, z)
    assert not np.any(c)


@pytest.fixture(scope="module")
def ipm_offsets():
    """The salient IPM, seed 3, offsets -0.15/+0.2 A and a 2 % low phase b (not tuned on)."""
    return _case("ipm", seed=3, current_offset_a=-0.15, current_offset_b=0.2, current_gain_b=0.98)


@pytest.mark.parametrize("method", TRACKING)
def test_ipm_with_sensor_offsets_and_mismatch(method, ipm_offsets):
    s = ipm_offsets[0]
    b, err = _window_errors(ipm_offsets, method)
    assert err["idle"] < 0.01
    assert err["after load step"] < 0.005
    assert err["after speed step"] < 0.005
    last = s.t > s.t[-1] - 1.0
    assert abs(np.mean(b.omega_hat[last] - s.omega[last])) < 5e-4 * np.mean(s.omega[last])


@pytest.mark.parametrize("method", (*TRACKING, "flux_pll"))
def test_table_1_ramp_not_tuned_on(method):
    """The Table 1 motor under FOC with PWM (1 us dead time), ADC and noise, seed 3: a
    ramp 10 -> 40 rad/s at 60 rad/s^2 (2 pu/s of 30 rad/s) under 0.5 N m; within 1 %
    from 0.2 s after the ramp starts, 0.2 % in the hold after it."""
    sc = foc_ramp_load(
        duration=2.0,
        speed_times=(0.0, 0.3, 0.8),
        speed_values=(10.0, 10.0, 40.0),
        load_times=(0.0,),
        load_values=(0.5,),
    )
    drive = replace(
        TABLE_1_FOC, converter="pwm", dead_time=1e-6, current_noise_std=0.01, current_lsb=0.005
    )
    plant = replace(TABLE_1, tau_l=0.0)
    s = simulated(sc, plant, drive, 4000.0, seed=3)
    b = make_estimator(plant, EstimatorParams(method=method)).update(s.t, s.i_ab, s.v_ab)
    err = window_errors(s.t, b.omega_hat, s.omega, (("ramp", 0.5, 0.8), ("hold", 1.0, None)))
    assert err["ramp"] < 0.01
    assert err["hold"] < 0.002


@pytest.fixture(scope="module")
def ramps_seed_5():
    return _case("ramps", seed=5)


@pytest.mark.parametrize("method", (*TRACKING, "flux_pll"))
def test_ipm_ramps_through_zero(method, ramps_seed_5):
    """The shipped ramp case at seed 5 (the windows table is seed 0): within 1 % from
    0.2 s after each ramp starts, through zero too (of the 0.1-pu floor; measured
    0.49 % frequency, 0.56 % frequency_rls; 1.7 % before the harmonic comb)."""
    _, err = _window_errors(ramps_seed_5, method)
    assert err["ramp 2 pu/s"] < 0.01
    assert err["hold 0.9 pu"] < 0.01
    assert err["hold -0.5 pu"] < 0.01
    if method != "flux_pll":  # a back-EMF observer does not hold through zero speed
        assert err["ramp 3 pu/s through 0"] < 0.01


def _with_and_without_comb(monkeypatch, motor, t, i, v):
    """``frequency``'s estimates on the float path (where the module's constants are
    read at run time) with the comb and without it (its span set to 0)."""
    out = []
    for span in (tracking.COMB_MAX, 0.0):
        for holder in tracking.holders("COMB_MAX"):
            monkeypatch.setattr(holder, "COMB_MAX", span)
        est = make_estimator(motor, EstimatorParams(method="frequency"))
        est.kernel = False
        out.append(est.update(t, i, v).omega_hat)
    return out


def test_the_comb_is_what_holds_the_ramp_through_zero(ramps_seed_5, monkeypatch):
    """The same record on the float path without the comb (its span set to 0): the
    dead time's ripple comes back (1.7 % of the floor measured at seed 0)."""
    s, motor, windows, floor = ramps_seed_5
    errs = [
        window_errors(s.t, w, s.omega, windows, floor)
        for w in _with_and_without_comb(monkeypatch, motor, s.t, s.i_ab, s.v_ab)
    ]
    with_comb, without = (e["ramp 3 pu/s through 0"] for e in errs)
    assert with_comb < 0.01 < without
    assert with_comb < 0.6 * without


@pytest.mark.parametrize("method", (*TRACKING, "flux_pll"))
def test_ramp_through_zero_not_tuned_on(method):
    """Held out: the IPM ramped at 1.5 pu/s from +0.6 to -0.6 pu under 0.5 pu load
    (7 N m, not the shipped 0.3 pu), seed 7. Within 1 % of the 0.1-pu floor through
    zero (measured 0.67 %, frequency_rls 0.43 %; frequency_rls 1.18 % while its line
    placed every rate at the newest rate's delay, which the comb makes grow as the
    speed falls). flux_pll given the dead-time voltage (its true parameters: the
    inverter's u_dc t_dead f_s = 4.32 V) 0.42 % (0.73 % before its PLL's bandwidth
    rose with the acceleration); without it, it loses the rotor in the crossing."""
    sc, drive, motor, plant, fs, _ = foc_case(CONFIG / "foc_ramps_ipm.yaml", {})
    sc = foc_ramp_load(
        duration=2.0,
        speed_times=(0.0, 0.3, 1.1),
        speed_values=(94.25, 94.25, -94.25),
        load_times=(0.0,),
        load_values=(7.0,),
    )
    s = simulated(sc, plant, drive, fs, seed=7)
    u_dt = drive.u_dc * drive.dead_time * fs if method == "flux_pll" else 0.0
    p = EstimatorParams(method=method, dead_time_voltage=u_dt)
    b = make_estimator(motor, p).update(s.t, s.i_ab, s.v_ab)
    err = window_errors(s.t, b.omega_hat, s.omega, (("ramp", 0.5, 1.1), ("hold", 1.3, None)), 15.71)
    assert err["ramp"] < 0.01
    assert err["hold"] < 0.002


def test_low_speed_under_load_with_dead_time_not_tuned_on(monkeypatch):
    """The Table 1 motor held at 5 rad/s (15 rad/s electrical, 2.4 Hz) under 1 N m, FOC
    with PWM and 2 us dead time, seed 2: the dead time's 6th harmonic (14 Hz) sits
    inside the band of the fast law at its floor. Within 5 % over the last 2 s
    (measured 3.5 %; 14.7 % before the comb), and the comb is what holds it: on the
    float path without it the error is over twice as large."""
    sc = foc_ramp_load(
        duration=3.0,
        speed_times=(0.0,),
        speed_values=(5.0,),
        load_times=(0.0,),
        load_values=(1.0,),
    )
    drive = replace(TABLE_1_FOC, converter="pwm", dead_time=2e-6)
    plant = replace(TABLE_1, tau_l=0.0)
    s = simulated(sc, plant, drive, 4000.0, seed=2)
    errs = [
        window_errors(s.t, w, s.omega, (("w", 1.0, None),))["w"]
        for w in _with_and_without_comb(monkeypatch, plant, s.t, s.i_ab, s.v_ab)
    ]
    assert errs[0] < 0.05
    assert errs[1] > 2.0 * errs[0]


def test_the_comb_does_not_slow_a_start_from_standstill(monkeypatch):
    """Held out: the IPM drive's start from standstill (0 to 78.5 rad/s in about 0.1 s
    under FOC with PWM and dead time), seed 3, float path with and without the comb.
    The comb fades in over 0.2 s after the signals appear, and its length and blend
    follow the speed the rates show, not only the law's estimate (which lags in the
    start): RMS error over the first 0.4 s within 1.1x of the comb-less law's and
    within 1 % of the final speed no more than 1 ms later (measured 1.02x, 0.25 ms;
    without the fade-in 1.18x, 1.5 ms; set by the law's estimate alone as well 1.42x,
    5.8 ms)."""
    sc, drive, motor, plant, fs, _ = foc_case(CONFIG / "foc_idle_load_step_ipm.yaml", {})
    s = simulated(sc, plant, drive, fs, seed=3)
    n = int(0.4 * fs)
    t, omega = s.t[:n], s.omega[:n]
    rms, settled = [], []
    for w in _with_and_without_comb(monkeypatch, motor, t, s.i_ab[:n], s.v_ab[:n]):
        e = w - omega
        rms.append(np.sqrt(np.mean(e * e)))
        settled.append(t[np.nonzero(np.abs(e) > 0.01 * abs(omega[-1]))[0][-1]])
    assert rms[0] < 1.1 * rms[1]
    assert settled[0] < settled[1] + 0.001


def _comb_run(z, dt, w_b, excited=None, auto=True):
    hist = np.zeros(tracking.COMB_SAMPLES)
    cb = tracking.fresh_comb()
    out, lag = np.zeros(len(z)), np.zeros(len(z))
    for k, x in enumerate(z):
        exc = True if excited is None else bool(excited[k])
        # n_p 1 and an infinite rate noise: the comb's speed is w_b as given
        out[k], lag[k], cb = tracking.comb_step(
            hist, cb, float(x), dt, w_b, 1.0, math.inf, exc, auto
        )
    return out, lag


def test_rls_line_places_each_rate_at_its_own_delay():
    """Closed form: rates of a line omega(t) = 3 + 40 t, each the speed d_j before its
    sample (d_j growing from 1 to 20 ms, as the comb's delay does as the speed
    falls), give the line's value now and its slope, at every step; one common
    delay (the newest rate's) for all of them would not."""
    h, n = 2.5e-4, 400
    t = np.arange(n) * h
    d = 1e-3 + 19e-3 * np.arange(n) / (n - 1)

    def fit(told_delays):
        big_w = tbar = zbar = stt = stz = slope = 0.0
        out = []
        for k in range(n):
            z = 3.0 + 40.0 * (t[k] - d[k])
            w, slope, big_w, tbar, zbar, stt, stz = tracking.rls_line(
                big_w, tbar, zbar, stt, stz, slope, h, z, 1.0, told_delays[k], 0.02
            )
            out.append((w, slope))
        return np.array(out)

    exact = fit(d)[2:]
    np.testing.assert_allclose(exact[:, 0], 3.0 + 40.0 * t[2:], rtol=0, atol=1e-9)
    np.testing.assert_allclose(exact[:, 1], 40.0, rtol=1e-9)
    # the same rates placed at the newest rate's delay (the line through them read at
    # +d): tilted, slope 40 (1 - dd/dt) = 32.4, and 0.15 rad/s low at the end
    w, slope = fit(np.zeros(n))[-1]
    assert slope == pytest.approx(40.0 * (1.0 - 19e-3 / ((n - 1) * h)), rel=1e-6)
    assert (3.0 + 40.0 * t[-1]) - (w + slope * d[-1]) > 0.1


def test_comb_nulls_every_sixth_harmonic_and_keeps_a_line():
    """Closed form: at omega_c = 2 pi / (6 * 20 ms) (the fast law at its floor, beta 1)
    the comb is the mean of the last 80 rates at 4 kHz: the 6th and 12th harmonics
    vanish, a line comes out as its value 39.5 samples ago, and that is the delay
    reported. In the first COMB_SETTLE / FAST_MIN = 0.2 s of rates it fades in:
    z + beta (mean - z) with beta = (k + 1) dt FAST_MIN / COMB_SETTLE."""
    dt, w_c = 1 / 4000, 2 * np.pi / (6 * 0.02)
    assert tracking.BW_FRACTION * w_c < tracking.FAST_MIN  # fully blended in
    k = np.arange(1200)
    line = 3.0 + 50.0 * k * dt
    z = line + 2.0 * np.sin(6 * w_c * k * dt + 0.3) + 0.5 * np.sin(12 * w_c * k * dt)
    out, lag = _comb_run(z, dt, w_c)
    n = 80
    settled = int(tracking.COMB_SETTLE / (tracking.FAST_MIN * dt))  # 800 rates
    full = k >= settled
    np.testing.assert_allclose(out[full], 3.0 + 50.0 * (k[full] - (n - 1) / 2) * dt, atol=1e-9)
    np.testing.assert_allclose(lag[full], (n - 1) * dt / 2, rtol=1e-12)
    # fading in: beta 0.5 at the 400th rate, the mean there the line 39.5 samples ago
    j = 399
    beta = (j + 1) * dt * tracking.FAST_MIN / tracking.COMB_SETTLE
    assert beta == pytest.approx(0.5)
    mean = 3.0 + 50.0 * (j - (n - 1) / 2) * dt
    assert out[j] == pytest.approx(z[j] + beta * (mean - z[j]), abs=1e-9)
    assert lag[j] == pytest.approx(beta * (n - 1) * dt / 2, rel=1e-12)
    # while the history fills, the mean of what there is (and its delay)
    beta = 11 * dt * tracking.FAST_MIN / tracking.COMB_SETTLE
    assert out[10] == pytest.approx(z[10] + beta * (np.mean(z[:11]) - z[10]), rel=1e-12)
    assert lag[10] == pytest.approx(beta * 10 * dt / 2)


def test_comb_blend_gap_gain_and_large_sums():
    dt = 1 / 4000
    z = np.full(400, 7.0) + np.sin(np.arange(400))
    # above twice the floor speed: the rate as it is, no delay
    fast = 2.5 * tracking.FAST_MIN / tracking.BW_FRACTION
    out, lag = _comb_run(z, dt, fast)
    np.testing.assert_array_equal(out, z)
    assert not lag.any()
    # an explicit gain (not auto): as it is
    out, lag = _comb_run(z, dt, 10.0, auto=False)
    np.testing.assert_array_equal(out, z)
    # a sample without a rate empties the history: the next is taken as it is, and
    # the comb fades in again from there
    exc = np.ones(400, dtype=bool)
    exc[200] = False
    out, _ = _comb_run(z, dt, 10.0, excited=exc)
    assert out[201] == z[201]
    beta = 2 * dt * tracking.FAST_MIN / tracking.COMB_SETTLE
    assert out[202] == pytest.approx(z[202] + beta * 0.5 * (z[201] - z[202]), rel=1e-12)
    # rates of 1e7 rad/s rebase the prefix sums (beyond 1e8) and stay exact; more
    # rates than the history holds (1200 > 1024) wrap the ring
    big = 1e7 + np.sin(np.arange(1200))
    out, _ = _comb_run(big, dt, 10.0)
    n = int(np.floor(tracking.COMB_MAX / dt + 0.5))
    assert out[-1] == pytest.approx(np.mean(big[-n:]), abs=1e-6)


def test_flux_pll_with_sensor_offsets_not_tuned_on(robot_offsets, ipm_offsets):
    """flux_pll's offset rejection on the held-out offsets and seeds above (the windows
    table's cases, seed 0, were its development cases). Measured here: robot 0.72 %
    idle, 0.92 % load recovery, 0.25 % steady (0.83, 1.18 and 0.31 % with a 0.1-s
    mean of the flux's DC instead of 20 electrical radians); IPM 0.22 % idle,
    0.19/0.21 % after the steps (22 % and 5 % before the rejection, on the seed-0
    cases)."""
    _, err = _window_errors(robot_offsets, "flux_pll")
    assert err["idle"] < 0.01
    assert err["load recovery"] < 0.01  # the 1 %
    assert err["steady"] < 0.005
    _, err = _window_errors(ipm_offsets, "flux_pll")
    assert err["idle"] < 0.005
    assert err["after load step"] < 0.005  # the 0.5 %
    assert err["after speed step"] < 0.005


def _pll_frequency(b):
    """flux_pll's PLL frequency per sample (psi of the excited samples, held between)."""
    idx = np.where(b.excited, np.arange(len(b.psi)), 0)
    np.maximum.accumulate(idx, out=idx)
    return b.psi[idx]


def test_flux_pll_steady_state_through_the_speed_law(robot):
    """flux_pll's PLL frequency tracked by the frequency methods' speed law, on held-out
    seeds (the windows table is seed 0). Measured: robot (seed 7) 0.07 % idle, 0.54 %
    load recovery, 0.091 % steady; IPM (seed 5) 0.027 % after the load step, 0.059 %
    after the speed step. The PLL's frequency as it is (the output before the law):
    0.43 %, 0.54 %, 0.24 % and 0.26 %, 0.23 %. Asserted: the targets' 1 % where they
    are 1 %, 0.2 % / 0.1 % in steady state, and at most half the PLL's own error there."""
    s, _, windows, floor = robot
    b, err = _window_errors(robot, "flux_pll")
    raw = window_errors(s.t, _pll_frequency(b), s.omega, windows, floor)
    assert err["idle"] < 0.01
    assert err["load recovery"] < 0.01
    assert err["steady"] < 0.002
    assert err["steady"] < 0.5 * raw["steady"]
    ipm = _case("ipm", seed=5)
    s, _, windows, floor = ipm
    b, err = _window_errors(ipm, "flux_pll")
    raw = window_errors(s.t, _pll_frequency(b), s.omega, windows, floor)
    for w in ("after load step", "after speed step"):
        assert err[w] < 0.001, w
        assert err[w] < 0.5 * raw[w], w
