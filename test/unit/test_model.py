"""Model (4)-(6), drive (37)-(40), simulator and noise: physical invariants."""

import numpy as np
import pytest
from sensorless_speed.drive import drive_derivatives
from sensorless_speed.model import motor_derivatives, power_balance
from sensorless_speed.noise import W_DEN, W_NUM, ShapedNoise
from sensorless_speed.params import DriveParams, MotorParams
from sensorless_speed.scenarios import constant, paper_step
from sensorless_speed.simulate import Samples, Simulator, simulate


def test_energy_balance_over_start_up_and_step(motor):
    # Electrical input = copper loss + magnetic energy change + mechanical
    # power, and mechanical power = kinetic change + friction + load.
    sc = paper_step(step_time=1.0, duration=2.0)
    s = simulate(sc, motor, DriveParams(), sample_rate=20000.0)
    e = power_balance(s.t, s.i_ab_true, s.v_ab, s.omega, s.theta, motor)
    assert e["input"] > 100.0  # a real exchange of energy took place
    assert abs(e["residual"]) < 1e-5 * e["input"]
    # The same from the electrical side alone: input = copper + magnetic + mechanical.
    p_mech = np.trapezoid(s.omega * s.tau_e, s.t)
    assert e["input"] == pytest.approx(e["copper"] + e["magnetic"] + p_mech, rel=1e-5)


def test_steady_state_runs_at_synchronous_speed(motor, steady_60, short_step):
    # The set-point filter's slow pole (2 rad/s) has decayed to < 1e-7 by then.
    s = steady_60
    assert np.abs(s.omega[s.t > 9.0] - 60.0 / motor.n_p).max() < 1e-5
    _, s = short_step
    after = s.t > 14.0
    assert np.abs(s.omega[after] - 66.0 / motor.n_p).max() < 1e-5
    # Electrical angle locked to the drive: the current amplitude is constant.
    a_i = np.hypot(s.i_ab[after, 0], s.i_ab[after, 1])
    assert np.ptp(a_i) < 1e-4 * a_i.mean()
    assert 80.0 < a_i.mean() < 100.0  # "about 90 A" of DESIGN.md


def test_rk4_converges_at_fourth_order(motor):
    sc = paper_step(duration=0.5)
    ref = simulate(sc, motor, sample_rate=1000.0, max_step=1e-5)
    errs = []
    for h in (1e-3 / 2, 1e-3 / 4):
        s = simulate(sc, motor, sample_rate=1000.0, max_step=h)
        errs.append(np.abs(s.i_ab - ref.i_ab).max())
    order = np.log2(errs[0] / errs[1])
    assert 3.5 < order < 4.5


def test_derivatives_match_equations(motor):
    i1, i2, w, th, v1, v2 = 3.0, -2.0, 10.0, 0.2, 50.0, 20.0
    d = motor_derivatives(i1, i2, w, th, v1, v2, 0.01, motor)
    cp = motor.n_p * np.array([-np.sin(motor.n_p * th), np.cos(motor.n_p * th)])
    i = np.array([i1, i2])
    di = (-motor.R * i - motor.lambda_m * w * cp + np.array([v1, v2])) / motor.L
    dw = (-motor.f * w + motor.lambda_m * i @ cp - 0.01) / motor.j
    np.testing.assert_allclose(d, [*di, dw, w], rtol=1e-14)
    dr = DriveParams(lambda1=2.0, lambda2=5.0)
    assert drive_derivatives(1.0, 0.5, 3.0, 2.0, 60.0, 60.0, dr) == (118.0, 2.5, 114.0, 5.0, 2.0)


def test_drive_filter_reaches_set_points_without_overshoot(motor):
    s = simulate(constant(xi0=30.0, duration=6.0), motor, DriveParams(A0=12.0), sample_rate=200)
    a_v = np.hypot(s.v_ab[:, 0], s.v_ab[:, 1])
    assert a_v.max() <= 12.0 + 1e-9  # critically damped product of real poles
    assert a_v[-1] == pytest.approx(
        12.0 * (1 - 5 / 3 * np.exp(-12) + 2 / 3 * np.exp(-30)), rel=1e-6
    )


def test_streaming_simulation_equals_one_run(motor):
    sc = paper_step(duration=1.0, noise_power=0.1)
    whole = simulate(sc, motor, sample_rate=1000.0, seed=7)
    sim = Simulator(motor, DriveParams(), sc, 1000.0, seed=7)
    parts = Samples.concatenate([sim.run(n) for n in (1, 300, 450, 250)])
    np.testing.assert_array_equal(parts.t, whole.t)
    np.testing.assert_allclose(parts.i_ab, whole.i_ab, rtol=0, atol=1e-12)


def test_shaped_noise_has_the_variance_of_w():
    # For W = b0 / (a2 s^2 + a1 s + 1) and white noise of intensity N,
    # var = N b0^2 / (2 a1); with N / Ts per held sample at 10 kHz the ZOH
    # discretisation matches the continuous filter closely.
    n = ShapedNoise(power=0.1, sample_time=1e-4, channels=2, seed=3)
    x = n.draw(2_000_000)[20000:]
    expected = 0.1 * W_NUM[0] ** 2 / (2 * W_DEN[1])
    assert np.var(x[:, 0]) == pytest.approx(expected, rel=0.05)
    assert np.var(x[:, 1]) == pytest.approx(expected, rel=0.05)
    assert abs(np.corrcoef(x[:, 0], x[:, 1])[0, 1]) < 0.02
    a = ShapedNoise(0.1, 1e-3, seed=5).draw(1000)
    b = ShapedNoise(0.1, 1e-3, seed=5)
    np.testing.assert_allclose(np.vstack([b.draw(400), b.draw(600)]), a, atol=1e-15)


def test_noise_only_on_measured_current(motor):
    sc = constant(xi0=20.0, duration=0.5, noise_power=0.1)
    s = simulate(sc, motor, sample_rate=1000.0, seed=1)
    clean = simulate(constant(xi0=20.0, duration=0.5), motor, sample_rate=1000.0)
    np.testing.assert_allclose(s.i_ab_true, clean.i_ab, atol=1e-12)
    np.testing.assert_allclose(s.v_ab, clean.v_ab, atol=1e-12)
    assert np.std(s.i_ab - s.i_ab_true) > 1e-3


def test_motor_params_defaults_are_table_1():
    m = MotorParams()
    assert (m.L, m.R, m.j, m.n_p, m.lambda_m, m.f, m.tau_l) == (
        3.4e-3,
        0.47,
        1.6e-3,
        3,
        0.4,
        0.001,
        0.01,
    )
