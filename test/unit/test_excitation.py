"""Excitation with physical meaning, amplitude-independent bandwidths, FOC targets.

Cases the estimators were not tuned on: pure noise at two scales 1e5 apart, a
100:1 amplitude drop and rise, a regressor that drops 100:1 for the RLS, and
field-oriented drives on two motors with published parameters (Table 1 and
the 2.2-kW interior PMSM), ZOH and PWM, with current noise and ADC steps.
"""

from pathlib import Path

import numpy as np
import pytest
from records import simulated
from sensorless_speed.config import load_params_file
from sensorless_speed.estimators import estimate, make_estimator
from sensorless_speed.excitation import NoiseFloor
from sensorless_speed.methods import names
from sensorless_speed.params import EstimatorParams, MotorParams
from sensorless_speed.scenarios import scenario_from_mapping

CONFIG = Path(__file__).resolve().parents[2] / "config"
FS = 4000.0


@pytest.mark.parametrize("sigma", [1e-3, 100.0])
def test_noise_floor_measures_white_noise_at_any_scale(sigma):
    rng = np.random.default_rng(1)
    n = 40000
    dt = np.full(n, 1e-3)
    z = sigma * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    z += 50 * sigma * np.exp(1j * 20.0 * np.arange(n) * 1e-3)  # a slow rotating signal
    est = NoiseFloor(tau=0.1, floor=1e-9)
    out = np.concatenate([est.update(dt[a : a + 777], z[a : a + 777]) for a in range(0, n, 777)])
    p = 2 * sigma**2  # E|n|^2 of complex noise with variance sigma^2 per component
    assert np.median(out[1000:]) == pytest.approx(p, rel=0.05)
    whole = NoiseFloor(tau=0.1, floor=1e-9).update(dt, z)
    np.testing.assert_allclose(out, whole, rtol=1e-12)  # streaming == array


def test_a_burst_moves_the_noise_floor_by_a_bounded_factor():
    rng = np.random.default_rng(2)
    n = 5000
    z = 1e-2 * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    z[3000:] += 10.0  # a step 700 times the noise
    out = NoiseFloor(tau=0.1, floor=1e-9).update(np.full(n, 1e-3), z)
    before = out[2999]
    assert out[3000:3010].max() < 1.5 * before  # an arithmetic mean would jump 1e5-fold
    assert out[-1] == pytest.approx(before, rel=0.3)


@pytest.mark.parametrize("method", names(has_angle=False))
def test_estimate_never_moves_on_signals_below_the_floor(method):
    # Pure noise on both signals, at the scale of a small drive and of a large one.
    m = MotorParams()
    rng = np.random.default_rng(3)
    n = 20000
    t = np.arange(n) / FS
    for scale in (1e-3, 1e2):
        i = scale * rng.standard_normal((n, 2))
        v = scale * rng.standard_normal((n, 2))
        r = estimate(t, i, v, m, EstimatorParams(method=method, omega0=7.0))
        assert r.n_excited < 5e-3 * n
        assert np.abs(r.omega_hat - 7.0).max() < 0.05 * 7.0 * (r.n_excited > 0) + 1e-12


@pytest.mark.parametrize("method", names(kernel_step="frequency"))
@pytest.mark.parametrize("rho, bias_max, turn_off_max", [(10.0, 0.025, 5), (1.0, 0.15, 50)])
def test_a_signal_within_its_per_sample_noise_carries_the_speed_without_bias(
    method, rho, bias_max, turn_off_max
):
    """The voltage alone at a per-sample SNR rho = |v|^2 / E|n|^2 of 10 and of 1 (the
    reference of a drive idling at low speed under dead time is like this), the current
    pure noise, 30 rad/s, seeds 11 and 12. Every sample carries a rate (the presence
    test; a per-sample test |x|^2 > min_snr^2 N passed 1 % of them at rho = 10, none at
    1), the estimate's mean over the fifth second is within bias_max [rad/s] of the
    speed (measured at most 0.015 and 0.099; +0.73 and +5.5 when the comb's length
    followed the noisy rate itself, a 2.4 % and an 18 % bias), and when the signal
    vanishes at 5 s no more than turn_off_max samples still carry a rate (measured 3
    and 33: the evidence falls by about rho a sample)."""
    m = MotorParams()
    t = np.arange(0, 6.0, 1 / FS)
    n = len(t)
    omega = 30.0
    th = m.n_p * omega * t + 0.3
    amp = np.where(t < 5.0, 1.0, 0.0)
    sigma = np.sqrt(1.0 / (2.0 * rho))
    for seed in (11, 12):
        rng = np.random.default_rng(seed)
        v = amp[:, None] * np.column_stack((np.cos(th), np.sin(th)))
        v = v + sigma * rng.standard_normal((n, 2))
        i = 0.01 * sigma * rng.standard_normal((n, 2))
        r = estimate(t, i, v, m, EstimatorParams(method=method))
        assert r.excited[(t > 0.1) & (t < 5.0)].all()
        k = (t > 4.0) & (t < 5.0)
        assert abs(np.mean(r.omega_hat[k]) - omega) < bias_max
        assert np.count_nonzero(r.excited & (t >= 5.0)) <= turn_off_max


def _rotating(t, omega, n_p=3, theta0=0.2):
    phase = n_p * np.concatenate(([0.0], np.cumsum(np.diff(t) * omega[1:]))) + theta0
    return np.column_stack((np.cos(phase), np.sin(phase)))


@pytest.mark.parametrize("method", names(kernel_step="frequency"))
def test_bandwidth_is_the_same_after_a_100_to_1_amplitude_drop(method):
    # Current only (a drive that publishes no voltage): 5 A, then 0.05 A, then 5 A;
    # speed steps 20 -> 25 rad/s at 1 s (high amplitude), 25 -> 30 at 3 s (low).
    t = np.arange(0, 6.0, 1 / FS)
    omega = np.where(t < 1.0, 20.0, np.where(t < 3.0, 25.0, 30.0))
    omega = np.where(t >= 5.0, 35.0, omega)
    amp = np.where((t >= 2.0) & (t < 4.5), 0.05, 5.0)
    i = amp[:, None] * _rotating(t, omega)
    w = 20.0
    r = estimate(t, i, np.zeros_like(i), MotorParams(), EstimatorParams(method=method, gain=w))
    err = omega - r.omega_hat
    k1, k3, n = int(1.0 * FS), int(3.0 * FS), int(0.6 * FS)
    high, low = err[k1 : k1 + n], err[k3 : k3 + n]
    # the same response at 1/100 the current: the bandwidth does not see the amplitude
    assert np.abs(high - low).max() < 0.02 * 5.0
    if method == "frequency":
        # closed form: the alpha-beta law C(s) = (2 w s + w^2) / s^2 acting on the
        # speed error seen through the filter centred at the estimate, 1 / (1 + s T)
        # (T = filter_T = 10 ms here): E / step = (1 + s T) s^2 / ((1 + s T) s^2 + C s^2)
        from scipy import signal

        T = EstimatorParams().filter_T
        tau = np.arange(n) / FS
        _, unit = signal.step(signal.lti([T, 1.0, 0.0, 0.0], [T, 1.0, 2 * w, w * w]), T=tau)
        assert np.abs(high - 5.0 * unit).max() < 0.02 * 5.0  # measured: 0.046 rad/s
    for at in (2.5, 4.0, 4.99, 5.99):  # drop, low, after the rise, after the last step
        k = int(at * FS)
        assert abs(err[k]) < 1e-3 * omega[k]


def _paper_signals(motor, omega, phi, t):
    """Rotating i, v whose regression (33) has the regressor phi and psi/phi = omega."""
    s = 0.8  # sin of the angle between current and voltage
    a_i = (motor.lambda_m * s - phi / motor.n_p) / motor.L
    a_v = omega * phi / s
    th = motor.n_p * omega * t
    i = a_i * np.column_stack((np.cos(th), np.sin(th)))
    dv = np.arcsin(s)  # S = i2 v1 - i1 v2 = a_i a_v sin(dv) = a_i a_v s
    v = a_v * np.column_stack((np.cos(th - dv), np.sin(th - dv)))
    return i, v


def test_paper_rls_converges_within_5_tau_whatever_the_regressor_history():
    m = MotorParams()
    t = np.arange(0, 4.0, 1 / FS)
    hist = t < 2.0
    i1, v1 = _paper_signals(m, 20.0, 0.5, t)
    i2, v2 = _paper_signals(m, 25.0, 0.005, t)  # a regressor 100 times smaller
    i = np.where(hist[:, None], i1, i2)
    v = np.where(hist[:, None], v1, v2)
    p = EstimatorParams(method="paper_rls")
    r = estimate(t, i, v, m, p)
    assert r.omega_hat[int(1.99 * FS)] == pytest.approx(20.0, rel=1e-6)
    k = int((2.0 + 5 * p.rls_memory()) * FS)
    assert abs(r.omega_hat[k] - 25.0) < 0.01 * 5.0  # within 1 % of the step after 5 tau


# -- field-oriented drives ----------------------------------------------------------
def _foc_case(cfg, seed=None, **drive_overrides):
    sim = load_params_file(CONFIG / f"{cfg}.yaml", "motor_sim")
    est = load_params_file(CONFIG / f"{cfg}.yaml", "speed_estimator")
    from sensorless_speed.params import DriveParams

    drive = DriveParams.from_mapping({**sim["drive"], **drive_overrides})
    s = simulated(
        scenario_from_mapping(sim["scenario"]),
        MotorParams.from_mapping(sim["motor"]),
        drive,
        sample_rate=sim["sample_rate"],
        seed=sim.get("seed", 0) if seed is None else seed,
    )
    return s, MotorParams.from_mapping(est["motor"])


FOC_CASES = {
    "table1_zoh": ("foc_idle_load_step", {}),
    "table1_pwm": ("foc_idle_load_step", {"converter": "pwm", "dead_time": 2e-6}),
    "ipm_pwm": ("foc_idle_load_step_ipm", {}),
    "ipm_zoh": ("foc_idle_load_step_ipm", {"converter": "zoh", "dead_time": 0.0}),
}


@pytest.fixture(scope="module", params=[(c, seed) for c in FOC_CASES for seed in (0, 11)])
def foc_run(request):
    """Each FOC case at seed 0 (the compare table's) and 11 (held out)."""
    case, seed = request.param
    cfg, overrides = FOC_CASES[case]
    return (f"{case}-seed{seed}", *_foc_case(cfg, seed=seed, **overrides))


#: The largest relative error measured over seeds 0 and 11 (2026-12-22, this code, the
#: test's own computation): (idle, after the load step, after the speed step, the last
#: second's mean). Asserted at MARGIN times these: a 1.5x regression fails.
MEASURED = {
    ("table1_zoh", "frequency"): (1.56e-03, 7.50e-04, 5.49e-04, 3.60e-06),
    ("table1_zoh", "frequency_rls"): (1.64e-03, 9.16e-04, 5.34e-04, 1.59e-05),
    ("table1_pwm", "frequency"): (4.21e-03, 3.72e-03, 1.81e-03, 1.74e-04),
    ("table1_pwm", "frequency_rls"): (3.23e-03, 3.61e-03, 1.75e-03, 1.58e-04),
    ("ipm_pwm", "frequency"): (2.80e-04, 1.19e-04, 2.08e-04, 2.06e-06),
    ("ipm_pwm", "frequency_rls"): (5.73e-04, 2.89e-04, 1.13e-04, 8.18e-07),
    ("ipm_zoh", "frequency"): (2.64e-04, 1.11e-04, 1.01e-04, 1.34e-07),
    ("ipm_zoh", "frequency_rls"): (2.78e-04, 1.47e-04, 6.40e-05, 2.92e-07),
}
MARGIN = 1.5
#: Below this the last second's mean error is rounding and sensor noise [-].
FINAL_FLOOR = 2e-6


@pytest.mark.parametrize("method", names(kernel_step="frequency"))
def test_frequency_methods_hold_through_idle_load_and_speed_steps(foc_run, method):
    """Default configuration, on the Table 1 motor (ZOH, and PWM with dead time) and the
    salient IPM (PWM, and ZOH): every sample of the idle period and from 0.5 s after the
    load and speed steps within MARGIN of what was measured (MEASURED: 0.42 % at worst,
    the Table 1 PWM case, 0.03-0.06 % on the IPM), and the last second's mean."""
    name, s, motor = foc_run
    r = estimate(s.t, s.i_ab, s.v_ab, motor, EstimatorParams(method=method))
    rel = np.abs(r.omega_hat - s.omega) / np.maximum(np.abs(s.omega), 1e-9)
    *windows, final_measured = MEASURED[(name.rsplit("-seed", 1)[0], method)]
    # idle (after start-up), from 0.5 s after the load step and after the speed step
    for (lo, hi), measured in zip(((0.5, 1.0), (1.5, 2.0), (2.5, 3.5)), windows, strict=True):
        sel = (s.t >= lo) & (s.t <= hi)
        assert rel[sel].max() < MARGIN * measured, (name, lo, rel[sel].max())
    last = s.t >= s.t[-1] - 1.0
    final = abs(np.mean(r.omega_hat[last]) - np.mean(s.omega[last])) / np.mean(s.omega[last])
    assert final < max(MARGIN * final_measured, FINAL_FLOOR), (name, final)
    # the idle current of the frictionless IPM is noise: only the voltage carries the speed
    if name.startswith("ipm"):
        idle = (s.t > 0.5) & (s.t < 1.0)
        assert np.abs(s.i_ab_true[idle]).max() < 0.05  # 1 % of rated: noise the loop feeds back


def _least_squares_fixed_point(i, v, m):
    # Written out here: (33) and the fixed point sum(phi psi) / sum(phi^2) of (34).
    a_i = np.hypot(i[:, 0], i[:, 1])
    a_v = np.hypot(v[:, 0], v[:, 1])
    S = i[:, 1] * v[:, 0] - i[:, 0] * v[:, 1]
    psi = S / a_i
    phi = m.n_p * (m.lambda_m * S / (a_i * a_v) - a_i * m.L)
    return float(np.sum(phi * psi) / np.sum(phi * phi)), float(np.mean(phi * phi))


def test_paper_and_paper_rls_reach_the_closed_form_fixed_point(foc_run):
    name, s, motor = foc_run
    last = s.t >= s.t[-1] - 1.0
    fixed, phi2 = _least_squares_fixed_point(s.i_ab[last], s.v_ab[last], motor)
    # the paper's gain is in regressor units: k = 20 / phi^2 is a 20/s bandwidth
    for method, gain in (("paper", 20.0 / phi2), ("paper_rls", 20.0)):
        r = estimate(s.t, s.i_ab, s.v_ab, motor, EstimatorParams(method=method, gain=gain))
        got = float(np.mean(r.omega_hat[last]))
        assert got == pytest.approx(fixed, rel=5e-3), (name, method)
    # and it is the paper's bias, not the speed (except where the voltage is along the EMF)
    assert abs(fixed - np.mean(s.omega[last])) > 0.02 * np.mean(s.omega[last])


def test_flux_pll_with_active_flux_on_the_salient_motor():
    s, motor = _foc_case("foc_idle_load_step_ipm")
    assert motor.salient and motor.L == motor.Lq
    r = estimate(s.t, s.i_ab, s.v_ab, motor, EstimatorParams(method="flux_pll"))
    last = s.t >= s.t[-1] - 1.0
    final = abs(np.mean(r.omega_hat[last]) - np.mean(s.omega[last])) / np.mean(s.omega[last])
    assert final < 5e-3
    # the same samples on the paper's non-salient motor gave these flux_pll rows
    # before the active flux: the shipped-bag results of flux_pll are unchanged


@pytest.mark.parametrize("method", names(kernel_step="frequency"))
def test_paper_step_stays_exact(motor, short_step, method):
    _, s = short_step
    r = estimate(s.t, s.i_ab, s.v_ab, motor, EstimatorParams(method=method))
    tail = s.t >= s.t[-1] - 1.0
    final = abs(np.mean(r.omega_hat[tail]) - np.mean(s.omega[tail])) / np.mean(s.omega[tail])
    assert final < 1e-6


def test_streaming_equals_array_with_both_signals(foc_run):
    _, s, motor = foc_run
    n = 6000
    for method in ("frequency", "frequency_rls", "paper_rls"):
        p = EstimatorParams(method=method)
        whole = estimate(s.t[:n], s.i_ab[:n], s.v_ab[:n], motor, p).omega_hat
        est = make_estimator(motor, p)
        parts = [
            est.update(
                s.t[a : min(a + 333, n)], s.i_ab[a : min(a + 333, n)], s.v_ab[a : min(a + 333, n)]
            ).omega_hat
            for a in range(0, n, 333)
        ]
        np.testing.assert_allclose(np.concatenate(parts), whole, rtol=1e-12, atol=1e-12)
