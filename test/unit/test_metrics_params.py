"""Metrics against closed forms; parameter and params-file validation."""

import numpy as np
import pytest
from sensorless_speed.config import flatten, load_params_file, unflatten
from sensorless_speed.metrics import (
    electrical_period,
    final_mean,
    period_mean,
    settling_times,
    summarize,
)
from sensorless_speed.params import DriveParams, EstimatorParams, MotorParams, ParameterError
from sensorless_speed.scenarios import make_scenario, paper_sine, paper_step, scenario_from_mapping


def test_settling_time_of_first_order_response():
    # x = 10 (1 - exp(-t / tau)) enters the 2 % band for good at tau ln 50.
    tau = 0.7
    t = np.arange(0, 20, 1e-4)
    x = 10 * (1 - np.exp(-t / tau))
    (ts,) = settling_times(t, x, [0.0])
    assert ts == pytest.approx(tau * np.log(50), abs=2e-4)


def test_settling_after_each_change_and_never():
    t = np.arange(0, 10, 1e-3)
    x = np.where(t < 5, 1 - np.exp(-t / 0.1), 2 - np.exp(-(t - 5) / 0.2))
    st = settling_times(t, x, [0.0, 5.0])
    assert st[0] == pytest.approx(0.1 * np.log(1 / 0.02), abs=2e-3)
    assert st[1] == pytest.approx(0.2 * np.log(1 / 0.04), abs=2e-3)  # 2 % of 2 from a unit step
    wobble = 1 + 0.5 * np.sin(2 * np.pi * t)
    assert settling_times(t, wobble)[0] is None


def test_summarize_final_rms_and_truth_optional():
    t = np.arange(0, 5, 1e-3)
    omega = np.full_like(t, 20.0)
    w_hat = np.full_like(t, 23.0)
    m = summarize(t, w_hat, omega, phi=np.full_like(t, 2.0))
    assert m.final_error == pytest.approx(-3.0) and m.rms_error == pytest.approx(3.0)
    assert m.excitation == pytest.approx(4.0) and m.samples == len(t)
    n = summarize(t, w_hat)
    assert n.final_error is None and n.rms_error is None and n.omega_true_final is None
    assert final_mean(t, t, 1.0) == pytest.approx(4.499, abs=1e-9)  # 3.999 .. 4.999


@pytest.mark.parametrize(
    ("build", "name"),
    [
        (lambda: MotorParams(L=0.0), "motor.L"),
        (lambda: MotorParams(L=-1e-3), "motor.L"),
        (lambda: MotorParams(R=float("nan")), "motor.R"),
        (lambda: MotorParams(n_p=2.5), "motor.n_p"),
        (lambda: MotorParams(n_p=0), "motor.n_p"),
        (lambda: MotorParams(lambda_m=-0.1), "motor.lambda_m"),  # 0: a reluctance motor
        (lambda: MotorParams(j=0), "motor.j"),
        (lambda: MotorParams(f=-1), "motor.f"),
        (lambda: DriveParams(lambda1=0), "drive.lambda1"),
        (lambda: DriveParams(A0=-1), "drive.A0"),
        (lambda: EstimatorParams(method="kalman"), "estimator.method"),
        (lambda: EstimatorParams(gain=-1.0), "estimator.gain"),
        (lambda: EstimatorParams(filter_T=-1), "estimator.filter_T"),
        (lambda: EstimatorParams(omega0=float("inf")), "estimator.omega0"),
        (lambda: MotorParams.from_mapping({"Lq": 1}), "motor.Lq"),
        (lambda: MotorParams.from_mapping({"L": "big"}), "motor.L"),
        (lambda: MotorParams.from_mapping([1, 2]), "motor"),
        (lambda: make_scenario("paper_nope"), "scenario.name"),
        (lambda: scenario_from_mapping({"duration": -1}), "scenario.duration"),
    ],
)
def test_invalid_parameters_name_themselves(build, name):
    with pytest.raises(ParameterError) as exc:
        build()
    msg = str(exc.value)
    assert msg.startswith(name) and "\n" not in msg


def test_n_p_given_as_float_integer_is_accepted():
    assert MotorParams(n_p=3.0).n_p == 3 and isinstance(MotorParams(n_p=3.0).n_p, int)


def test_scenarios_match_the_paper():
    s = paper_step()
    assert (s.xi0_at(199.9), s.xi0_at(200.0), s.gain) == (60.0, 66.0, 20.0)
    s = paper_sine()
    assert s.xi0_at(49.9) == 60.0
    assert s.xi0_at(60.0) == pytest.approx(60 + 0.06 * np.sin(12.0))
    assert s.gain == 50.0 and s.change_times() == [0.0, 50.0]
    s = make_scenario("paper_noise")
    assert (s.xi0, s.gain, s.noise_power) == (20.0, 5.0, 0.1)


def test_params_file_round_trip(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text(
        "/**:\n  ros__parameters:\n    motor: {L: 0.004}\n"
        "speed_estimator:\n  ros__parameters:\n    motor: {n_p: 4}\n"
        "    estimator: {method: frequency, gain: 5.0}\n"
    )
    p = load_params_file(f, "speed_estimator")
    assert p == {"motor": {"L": 0.004, "n_p": 4}, "estimator": {"method": "frequency", "gain": 5.0}}
    assert unflatten(flatten(p)) == p and flatten(p)["motor.L"] == 0.004
    assert MotorParams.from_mapping(p["motor"]).L == 0.004


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("- a\n- b\n", "must be a mapping"),
        ("speed_estimator: [1]\n", "ros__parameters"),
        ("a: {b: [}\n", "not valid YAML"),
        ("other_node:\n  ros__parameters: {}\n", "no section for node"),
        ("!!python/object:os.system {}\n", "not valid YAML"),
    ],
)
def test_bad_params_files_give_one_line(tmp_path, text, fragment):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(ParameterError) as exc:
        load_params_file(f, "speed_estimator")
    assert fragment in str(exc.value) and "\n" not in str(exc.value)
    with pytest.raises(ParameterError, match="cannot read"):
        load_params_file(tmp_path / "missing.yaml", "speed_estimator")


def test_period_mean_nulls_the_electrical_ripple_and_keeps_a_line():
    """A rotor (3 pole pairs) at angle W t + b sin(n_p W t) + c sin(6 n_p W t): it turns
    one electrical revolution in every 2 pi / (n_p W) whatever its ripple (+-12 % at the
    electrical frequency, as an offset's torque makes a light rotor swing, and 1 % at six
    times it), so its mean over any revolution is W, which the period mean returns to
    the integration's rounding, and the revolution's time is that period. A period
    from the instantaneous speed would be off by the ripple's second order (here more
    than 0.3 %). A ramp's period mean is the ramp itself; the ends, where the period
    leaves the record, and a standstill are NaN."""
    n_p, w0 = 3, 50.0
    p0 = 2 * np.pi / (n_p * w0)
    t = np.arange(0.0, 1.0, 1e-5)
    x = n_p * w0 * t + 0.3
    b, c = 0.12 / n_p, 0.01 / (6 * n_p)
    omega = w0 * (1.0 + n_p * b * np.cos(x) + 6 * n_p * c * np.cos(6 * x))
    pm = period_mean(t, omega, n_p)
    inside = np.isfinite(pm)
    assert np.all(inside[(t > 0.6 * p0) & (t < 1.0 - 0.6 * p0)])
    assert not inside[0] and not inside[-1]
    assert np.max(np.abs(pm[inside] - w0)) < 1e-6 * w0
    np.testing.assert_allclose(electrical_period(t, omega, n_p)[inside], p0, rtol=1e-6)
    assert np.max(np.abs(omega[inside] - w0)) > 0.12 * w0  # the ripple itself
    half = np.pi / (n_p * np.abs(omega))  # the instantaneous period's mean, for contrast
    integral = np.concatenate(([0.0], np.cumsum(0.5 * (omega[1:] + omega[:-1]) * 1e-5)))
    sel = (t > 2 * p0) & (t < 1.0 - 2 * p0)
    naive = (np.interp(t + half, t, integral) - np.interp(t - half, t, integral)) / (2 * half)
    assert np.max(np.abs(naive[sel] - w0)) > 0.003 * w0
    ramp = 20.0 + 30.0 * t
    pm = period_mean(t, ramp, n_p)
    ok = np.isfinite(pm)
    assert np.max(np.abs(pm[ok] - ramp[ok])) < 1e-9 * 50.0
    assert np.all(np.isnan(period_mean(t, np.zeros_like(t), n_p)))
    # a NaN sample costs the periods that span it, not the rest of the record
    gap = omega.copy()
    gap[50000] = np.nan
    pm_gap = period_mean(t, gap, n_p)
    near = np.abs(t - t[50000]) < 0.5 * p0
    assert np.all(np.isnan(pm_gap[near]))
    far = np.isfinite(pm) & (np.abs(t - t[50000]) > 0.6 * p0)
    np.testing.assert_allclose(pm_gap[far], period_mean(t, omega, n_p)[far], rtol=1e-12)


def test_window_errors_against_the_period_mean():
    """compare's window table: an estimate at the rotor's mean speed is off by the
    ripple's amplitude against the instantaneous truth and by (almost) nothing against
    its period mean; a window shorter than one period has no such sample (NaN)."""
    from sensorless_speed.metrics import window_errors

    n_p, w0, a = 3, 50.0, 0.25
    t = np.arange(0.0, 1.0, 1e-5)
    omega = w0 + a * np.sin(n_p * w0 * t)
    w_hat = np.full_like(t, w0)
    windows = (("steady", 0.2, 0.8), ("short", 0.5, 0.51))
    plain = window_errors(t, w_hat, omega, windows)
    mean = window_errors(t, w_hat, omega, windows, n_p=n_p)
    assert plain["steady"] == pytest.approx(a / (w0 - a), rel=1e-3)
    assert mean["steady"] < 2 * a * a / w0 / (w0 - a)
    assert np.isnan(mean["short"]) and plain["short"] > 0.0
