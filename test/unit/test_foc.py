"""FOC drive, converter and salient plant: designed bandwidths, closed forms, invariants.

Two motors with published parameters: the paper's Table 1 motor and the 2.2-kW
interior PMSM of motulator (L_q / L_d = 1.42, amplitude-invariant scaling).
"""

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from sensorless_speed.foc import (
    FocController,
    mtpa_currents,
    mtpa_d_current_of_magnitude,
    torque,
)
from sensorless_speed.frames import SQRT3, clarke, inverse_clarke, to_dq
from sensorless_speed.inverter import duty_cycles, mean_voltage, pwm_segments
from sensorless_speed.model import _salient_derivatives, motor_derivatives, power_balance
from sensorless_speed.motors import (
    IPM_2K2,
    IPM_2K2_FOC,
    TABLE_1,
    TABLE_1_FOC,
    TRACTION,
    TRACTION_FOC,
)
from sensorless_speed.params import DriveParams, MotorParams, ParameterError
from sensorless_speed.scenarios import constant, foc_dynamometer, foc_idle_load_step, foc_reversal
from sensorless_speed.simulate import FocSimulator, simulate

IPM_STEPS = dict(speed_values=(78.5, 78.5, 125.7), load_values=(0.0, 0.0, 7.0))


@pytest.fixture(scope="module")
def ipm_run():
    sc = foc_idle_load_step(**IPM_STEPS)
    return simulate(sc, IPM_2K2, IPM_2K2_FOC, sample_rate=4000.0)


@pytest.fixture(scope="module")
def table1_run():
    return simulate(foc_idle_load_step(), TABLE_1, TABLE_1_FOC, sample_rate=10000.0)


def _step_response(motor, drive, fs, axis):
    """Rotor held (huge inertia), a 2 A step of the d or q reference at t = 0."""
    locked = replace(motor, j=1e9, f=0.0, tau_l=0.0)
    sc = constant(duration=0.1, drive="foc", speed_times=(0.0,), speed_values=(0.0,))
    sim = FocSimulator(locked, drive, sc, fs)
    sim.controller.current_override = (2.0, 0.0) if axis == 0 else (0.0, 2.0)
    s = sim.run(int(0.03 * fs))
    i = to_dq(s.i_ab_true, motor.n_p * s.theta)[:, axis]
    return s.t, i


@pytest.mark.parametrize("motor,drive", [(TABLE_1, TABLE_1_FOC), (IPM_2K2, IPM_2K2_FOC)])
@pytest.mark.parametrize("axis", [0, 1])
def test_current_step_rise_time_is_the_designed_bandwidth(motor, drive, axis):
    fs = 10000.0
    t, i = _step_response(motor, drive, fs, axis)
    # first-order closed loop: 10-90 % rise time ln(9) / alpha_c
    design = np.log(9.0) / drive.current_bandwidth
    t10 = t[np.argmax(i >= 0.2)]
    t90 = t[np.argmax(i >= 1.8)]
    assert (t90 - t10) == pytest.approx(design, rel=0.2)
    assert i[-1] == pytest.approx(2.0, rel=1e-3)  # integral action: no steady-state error
    assert i.max() < 2.0 * 1.1  # well damped


def test_speed_loop_settles_and_current_is_torque_over_torque_constant(table1_run):
    s, m = table1_run, TABLE_1
    for t_end, w_ref in ((0.99, 20.0), (1.99, 20.0), (2.99, 30.0)):
        k = int(t_end * 10000)
        assert s.omega[k] == pytest.approx(w_ref, rel=1e-6)
    # steady state under the 1 N m load: tau_e = tau_l + f omega = K n_p lambda_m i_q
    k = int(1.99 * 10000)
    i_dq = to_dq(s.i_ab_true[k : k + 1], m.n_p * s.theta[k : k + 1])[0]
    expected = (1.0 + m.f * 20.0) / (m.torque_factor * m.n_p * m.lambda_m)
    assert i_dq[1] == pytest.approx(expected, rel=1e-4)
    assert abs(i_dq[0]) < 1e-6  # i_d = 0 on a non-salient motor


def test_salient_motor_runs_on_the_mtpa_closed_form(ipm_run):
    s, m = ipm_run, IPM_2K2
    k = int(2.95 * 4000)
    win = slice(k - 200, k)  # the mean over 50 ms removes the sampling ripple
    i_d, i_q = to_dq(s.i_ab_true[win], m.n_p * s.theta[win]).mean(axis=0)
    i_s = np.hypot(i_d, i_q)
    # MTPA angle from the current magnitude alone (Morimoto et al. 1990)
    assert i_d == pytest.approx(mtpa_d_current_of_magnitude(i_s, m), abs=1e-5)
    assert i_d < -0.1  # the reluctance torque is used
    # the torque is the 7 N m load, with the 3/2 of amplitude-invariant scaling
    tau = 1.5 * m.n_p * (m.lambda_m * i_q + (m.Ld - m.Lq) * i_d * i_q)
    # (the current at the sampling instants differs from its period mean by
    # 4e-4 relative at 4 kHz: the dq current moves within a ZOH period)
    assert tau == pytest.approx(7.0, rel=1e-3)
    assert s.omega[k] == pytest.approx(125.7, rel=1e-5)


def test_mtpa_inverse_is_consistent_with_the_torque():
    for tau in (0.5, 3.0, 14.0, -7.0):
        i_d, i_q = mtpa_currents(tau, IPM_2K2)
        assert torque(i_d, i_q, IPM_2K2) == pytest.approx(tau, rel=1e-12)
        assert i_d == pytest.approx(mtpa_d_current_of_magnitude(np.hypot(i_d, i_q), IPM_2K2))
    assert mtpa_currents(2.4, TABLE_1) == (0.0, pytest.approx(2.4 / (3 * 0.4)))


def test_idle_current_is_almost_zero_and_the_load_step_is_rejected(ipm_run):
    s = ipm_run
    idle = (s.t > 0.5) & (s.t < 1.0)
    assert np.abs(s.i_ab_true[idle]).max() < 1e-3  # frictionless: no current at idle
    after = (s.t > 1.5) & (s.t < 2.0)
    assert np.abs(s.omega[after] - 78.5).max() < 0.01 * 78.5
    assert np.mean(s.tau_e[after]) == pytest.approx(7.0, rel=1e-3)


def _reintegrate(motor, x0, segments, t0, tau_l):
    x, t = list(x0), t0
    for dur, u1, u2 in segments:
        sol = solve_ivp(
            lambda _t, y, a=u1, b=u2: motor_derivatives(*y, a, b, tau_l, motor),
            (t, t + dur),
            x,
            rtol=1e-12,
            atol=1e-12,
        )
        x, t = list(sol.y[:, -1]), t + dur
    return np.array(x)


@pytest.mark.parametrize("converter", ["zoh", "pwm"])
def test_published_samples_are_the_period_start_current_and_the_period_voltage(converter):
    # An independent integrator from sample k's state with the published voltage
    # of sample k must land on sample k + 1: the current is sampled at the period
    # start and the voltage is the one applied during the period.
    fs = 4000.0
    d = replace(IPM_2K2_FOC, converter=converter)
    sc = foc_idle_load_step(**IPM_STEPS, duration=1.3)
    s = simulate(sc, IPM_2K2, d, sample_rate=fs)
    for k in (int(0.02 * fs), int(1.25 * fs)):
        x0 = (s.i_ab[k, 0], s.i_ab[k, 1], s.omega[k], s.theta[k])
        u = s.v_ab[k]
        if converter == "zoh":
            segs = [(1 / fs, u[0], u[1])]
        else:
            segs = pwm_segments(duty_cycles(u[0], u[1], d.u_dc), d.u_dc, 1 / fs)
        tau_l = sc.tau_l_at(k / fs, 0.0)
        x1 = _reintegrate(IPM_2K2, x0, segs, k / fs, tau_l)
        np.testing.assert_allclose(x1[:2], s.i_ab[k + 1], atol=2e-5 * np.abs(s.i_ab[k + 1]).max())
        assert x1[2] == pytest.approx(s.omega[k + 1], rel=1e-8)


def test_pwm_period_mean_is_the_reference_in_the_linear_range():
    rng = np.random.default_rng(1)
    u_dc, Ts = 540.0, 2.5e-4
    for _ in range(200):
        mag = rng.uniform(0, u_dc / SQRT3)
        ang = rng.uniform(-np.pi, np.pi)
        u = (mag * np.cos(ang), mag * np.sin(ang))
        duties = duty_cycles(*u, u_dc)
        segs = pwm_segments(duties, u_dc, Ts)
        total = sum(s[0] for s in segs)
        mean = np.array([sum(s[0] * s[k] for s in segs) for k in (1, 2)]) / total
        assert total == pytest.approx(Ts, rel=1e-12)
        np.testing.assert_allclose(mean, u, atol=1e-9 * u_dc)
        np.testing.assert_allclose(mean_voltage(duties, u_dc), u, atol=1e-9 * u_dc)
        # every instantaneous voltage is one of the seven inverter vectors
        for _, v1, v2 in segs:
            assert np.hypot(v1, v2) == pytest.approx(2 * u_dc / 3, rel=1e-9) or (
                np.hypot(v1, v2) < 1e-9
            )


def test_carrier_peak_sample_is_the_ripple_free_current():
    # The average current over the carrier period centred on the sampling
    # instant (the carrier peak) equals the sample up to the curvature of the
    # fundamental, far inside the switching ripple.
    fs = 4000.0
    Ts = 1 / fs
    d = replace(IPM_2K2_FOC, converter="pwm")
    sc = foc_idle_load_step(**IPM_STEPS, duration=1.9)
    s = simulate(sc, IPM_2K2, d, sample_rate=fs)
    devs, ripples = [], []
    for k in range(int(1.8 * fs), int(1.8 * fs) + 8):
        x = [s.i_ab[k - 1, 0], s.i_ab[k - 1, 1], s.omega[k - 1], s.theta[k - 1]]
        t, ts, xs = (k - 1) * Ts, [], []
        for u in (s.v_ab[k - 1], s.v_ab[k]):
            for dur, u1, u2 in pwm_segments(duty_cycles(*u, d.u_dc), d.u_dc, Ts):
                sol = solve_ivp(
                    lambda _t, y, a=u1, b=u2: motor_derivatives(*y, a, b, 7.0, IPM_2K2),
                    (t, t + dur),
                    x,
                    rtol=1e-11,
                    atol=1e-12,
                    dense_output=True,
                )
                tt = np.linspace(t, t + dur, 60)
                ts.append(tt)
                xs.append(sol.sol(tt)[:2])
                x, t = list(sol.y[:, -1]), t + dur
        ts, xs = np.concatenate(ts), np.concatenate(xs, axis=1)
        win = (ts >= k * Ts - Ts / 2) & (ts <= k * Ts + Ts / 2)
        mean = np.trapezoid(xs[:, win], ts[win], axis=1) / Ts
        devs.append(np.abs(s.i_ab[k] - mean).max())
        ripples.append((xs.max(axis=1) - xs.min(axis=1)).max())
    assert max(ripples) > 0.05  # a real switching ripple of tenths of an ampere
    assert max(devs) < 0.1 * min(ripples)


def test_zero_sequence_and_clarke_round_trip():
    a, b, c = 1.0, -0.3, 0.2
    al, be, z = clarke(a, b, c)
    assert inverse_clarke(al, be, z) == pytest.approx((a, b, c))
    # a balanced set of peak X has length X
    th = 0.7
    phases = [np.cos(th - k * 2 * np.pi / 3) for k in range(3)]
    al, be, z = clarke(*phases)
    assert (al, be, z) == pytest.approx((np.cos(th), np.sin(th), 0.0), abs=1e-15)


def test_rotor_frame_derivatives_equal_the_paper_model_without_saliency():
    rng = np.random.default_rng(0)
    m = MotorParams()
    for _ in range(50):
        args = rng.normal(size=6) * (5, 5, 20, 3, 50, 50)
        a = motor_derivatives(*args, 0.01, m)
        b = _salient_derivatives(*args, 0.01, m)
        np.testing.assert_allclose(b, a, rtol=1e-11, atol=1e-9)


def test_energy_balance_covers_the_reluctance_torque():
    # Open-loop start of the salient motor: the reluctance torque does work
    # and the balance still closes (K = 3/2 on the electrical side).
    m = replace(IPM_2K2, f=0.002, tau_l=0.5)
    sc = constant(xi0=100.0, duration=1.5)
    s = simulate(sc, m, DriveParams(A0=60.0, lambda1=5.0, lambda2=10.0), sample_rate=20000.0)
    e = power_balance(s.t, s.i_ab_true, s.v_ab, s.omega, s.theta, m)
    i_dq = to_dq(s.i_ab_true, m.n_p * s.theta)
    reluctance = 1.5 * m.n_p * (m.Ld - m.Lq) * i_dq[:, 0] * i_dq[:, 1]
    assert np.trapezoid(np.abs(reluctance * s.omega), s.t) > 0.01 * e["input"]
    assert e["input"] > 10.0
    assert abs(e["residual"]) < 1e-5 * e["input"]


def test_salient_rk4_converges_at_fourth_order():
    sc = constant(xi0=60.0, duration=0.3)
    dr = DriveParams(A0=40.0)
    ref = simulate(sc, IPM_2K2, dr, sample_rate=1000.0, max_step=1e-5)
    errs = [
        np.abs(simulate(sc, IPM_2K2, dr, sample_rate=1000.0, max_step=h).i_ab - ref.i_ab).max()
        for h in (1e-3 / 2, 1e-3 / 4)
    ]
    assert 3.5 < np.log2(errs[0] / errs[1]) < 4.5


def test_reversal_passes_through_zero_speed():
    s = simulate(foc_reversal(), TABLE_1, TABLE_1_FOC, sample_rate=10000.0)
    assert s.omega.min() < -19.9 and s.omega[-1] == pytest.approx(-20.0, rel=1e-4)
    late = s.t > 0.5
    crossing = s.t[late][np.argmax(s.omega[late] < 0)]
    assert 1.4 < crossing < 1.6  # the ramp crosses zero at 1.5 s


def test_invalid_drive_settings_name_the_parameter():
    for kwargs, name in (
        ({"mode": "vf"}, "drive.mode"),
        ({"converter": "svm"}, "drive.converter"),
        ({"u_dc": -1.0}, "drive.u_dc"),
        ({"speed_bandwidth": 1e4}, "drive.speed_bandwidth"),
    ):
        with pytest.raises(ParameterError, match=name):
            DriveParams(**kwargs)
    with pytest.raises(ParameterError, match="current_bandwidth"):
        FocController(TABLE_1, TABLE_1_FOC, 1e-3)  # 1257 rad/s at 1 kHz
    with pytest.raises(ParameterError, match=r"L_d and motor\.L_q"):
        MotorParams(L_d=0.01)
    with pytest.raises(ParameterError, match="foc"):
        simulate(foc_reversal(), TABLE_1, DriveParams(mode="open_loop"))
    m = MotorParams(L_d=0.036, L_q=0.051)
    assert (m.L, m.salient) == (0.051, True)
    assert MotorParams(L=0.002).Ld == MotorParams(L=0.002).Lq == 0.002
    assert replace(MotorParams(), L=0.005).Lq == 0.005  # L changes a non-salient motor


# -- the test bench: a dynamometer holds the speed, the drive controls the current --------
def test_the_dynamometer_imposes_the_speed_profile_whatever_the_torque():
    """Closed form: under a current step of 0.6 pu the rotor keeps the profile (hold,
    ramp at 300 rad/s^2, hold) and its angle is the profile's integral (piecewise
    quadratic), to rounding."""
    sc = foc_dynamometer(
        duration=0.5,
        speed_times=(0.0, 0.1, 0.3),
        speed_values=(60.0, 60.0, 120.0),
        current_times=(0.0, 0.05, 0.052),
        current_values=(0.0, 0.0, 144.0),
    )
    s = simulate(sc, TRACTION, TRACTION_FOC, sample_rate=10000.0)
    t = s.t
    ramp = np.clip(t - 0.1, 0.0, 0.2)
    omega = 60.0 + 300.0 * ramp
    theta = 60.0 * t + 150.0 * ramp**2 + 60.0 * np.clip(t - 0.3, 0.0, None)
    np.testing.assert_allclose(s.omega, omega, rtol=0, atol=1e-9 * 120)
    np.testing.assert_allclose(s.theta, theta, rtol=0, atol=1e-8)
    assert np.abs(s.tau_e[t > 0.06]).min() > 50.0  # the torque is there, the speed ignores it


def test_torque_control_follows_the_mtpa_current_of_the_profile():
    """Closed form: 5 current-loop time constants after a 2-ms rise to 144 A (and while
    the magnitude ramps down at 288 A/s) the rotor-frame current sits on the MTPA curve
    at the profile's magnitude, within 0.5 % (ZOH converter, no noise: the loop's own
    tracking error of a ramp is about 288 / 3141.6 = 0.09 A)."""
    sc = foc_dynamometer(
        duration=0.6,
        speed_times=(0.0,),
        speed_values=(62.83,),
        current_times=(0.0, 0.05, 0.052, 0.1, 0.6),
        current_values=(0.0, 0.0, 144.0, 144.0, 0.0),
    )
    s = simulate(sc, TRACTION, TRACTION_FOC, sample_rate=10000.0)
    i_dq = to_dq(s.i_ab_true, TRACTION.n_p * s.theta)
    i_d, i_q = i_dq[:, 0], i_dq[:, 1]
    for at in (0.052 + 5 / 3141.6, 0.09, 0.2, 0.4):
        k = int(round(at * 10000.0))
        i_s = np.interp(at, [0.0, 0.05, 0.052, 0.1, 0.6], [0.0, 0.0, 144.0, 144.0, 0.0])
        want_d = mtpa_d_current_of_magnitude(i_s, TRACTION)
        assert np.hypot(i_d[k], i_q[k]) == pytest.approx(i_s, rel=5e-3)
        assert i_d[k] == pytest.approx(want_d, rel=5e-3)


def test_a_dynamometer_profile_cannot_step_and_currents_are_magnitudes():
    with pytest.raises(ParameterError, match="dynamometer"):
        foc_dynamometer(speed_times=(0.0, 0.1, 0.1), speed_values=(10.0, 10.0, 20.0))
    with pytest.raises(ParameterError, match="current_values"):
        foc_dynamometer(current_times=(0.0,), current_values=(-1.0,))


def test_the_traction_params_file_holds_the_published_motor():
    """config/foc_traction.yaml's plant and estimator model are motors.TRACTION (the
    published values, declared once in Python for the tests)."""
    from pathlib import Path

    from sensorless_speed.cases import foc_case

    config = Path(__file__).resolve().parents[2] / "config" / "foc_traction.yaml"
    _, drive, est, plant, _, _ = foc_case(config, {})
    assert plant == TRACTION
    assert (est.R, est.Ld, est.Lq, est.lambda_m, est.n_p) == (0.018, 0.00037, 0.0012, 0.066, 3)
    assert (drive.u_dc, drive.i_max, drive.current_bandwidth) == (300.0, 400.0, 3141.6)


def test_a_current_step_that_saturates_the_voltage_does_not_wind_up():
    """A true step to 144 A on the traction motor needs L_q di/dt far beyond u_dc / sqrt 3
    for the first samples: the current rises at the voltage limit and, with the
    integrators fed the realizable error e + (u_lim - u) / k_p, settles within 1 % of
    the reference from 2 ms after the step on, and stays (measured: 144.7 A 1.4 ms after
    it, 144.0 A from 1.7 ms). With the integrators taking the whole excess u_lim - u (a
    unit back-calculation) the 18-mOhm motor's current had reached 55 A after 1.6 ms
    and crept for L/R."""
    sc = foc_dynamometer(
        duration=0.08,
        speed_times=(0.0,),
        speed_values=(62.83,),
        current_times=(0.0, 0.05, 0.05),
        current_values=(0.0, 0.0, 144.0),
    )
    s = simulate(sc, TRACTION, TRACTION_FOC, sample_rate=10000.0)
    i_s = np.hypot(s.i_ab_true[:, 0], s.i_ab_true[:, 1])
    u = np.hypot(s.v_ab[:, 0], s.v_ab[:, 1])
    assert u[501:504].min() == pytest.approx(TRACTION_FOC.u_dc / np.sqrt(3.0))  # saturated
    after = s.t >= 0.052
    assert np.abs(i_s[after] - 144.0).max() < 0.01 * 144.0
    # the other drive (drive.anti_windup excess, the default): the same step creeps
    s = simulate(sc, TRACTION, replace(TRACTION_FOC, anti_windup="excess"), sample_rate=10000.0)
    i_s = np.hypot(s.i_ab_true[:, 0], s.i_ab_true[:, 1])
    assert i_s[np.searchsorted(s.t, 0.0516)] < 0.5 * 144.0
    with pytest.raises(ParameterError, match=r"drive\.anti_windup"):
        replace(TRACTION_FOC, anti_windup="clamp")
