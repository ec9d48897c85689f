"""Estimators against closed forms, exact synthetic signals and independent loops."""

import numpy as np
import pytest
from reference_loops import paper_loop
from sensorless_speed.estimators import estimate, make_estimator
from sensorless_speed.methods import names
from sensorless_speed.params import EstimatorParams, MotorParams
from sensorless_speed.recurrence import linear_recurrence
from synthetic import aligned_signals


def _closed_form_paper(i_ab, v_ab, m):
    # Written out here, independently of the package: in steady state (34)
    # settles where psi = omega_hat phi, i.e. omega_hat_e = X / (lambda_m X /
    # a_v + L a_i^2) with X = i1 v2 - i2 v1.
    X = i_ab[:, 0] * v_ab[:, 1] - i_ab[:, 1] * v_ab[:, 0]
    a_v = np.sqrt(v_ab[:, 0] ** 2 + v_ab[:, 1] ** 2)
    a_i2 = i_ab[:, 0] ** 2 + i_ab[:, 1] ** 2
    return X / (m.lambda_m * X / a_v + m.L * a_i2) / m.n_p


def test_paper_settles_at_the_closed_form_not_at_omega(motor, steady_60):
    s = steady_60
    r = estimate(s.t, s.i_ab, s.v_ab, motor, EstimatorParams(method="paper", gain=20.0))
    tail = s.t > 9.0
    expected = _closed_form_paper(s.i_ab[tail], s.v_ab[tail], motor)
    np.testing.assert_allclose(r.omega_hat[tail], expected, rtol=1e-7)
    # The known bias of DESIGN.md: about 23.98 rad/s while omega = 20 rad/s.
    assert r.omega_hat[-1] == pytest.approx(23.98, abs=0.01)
    assert s.omega[-1] == pytest.approx(20.0, abs=1e-5)


def test_frequency_settles_at_omega(motor, steady_60, short_step):
    for s in (steady_60, short_step[1]):
        r = estimate(s.t, s.i_ab, s.v_ab, motor, EstimatorParams(method="frequency", gain=20.0))
        tail = s.t > s.t[-1] - 1.0
        rel = np.abs(r.omega_hat[tail] - s.omega[tail]) / np.abs(s.omega[tail])
        assert rel.max() < 1e-4
        assert rel.max() < 1e-6  # in fact far better


def test_frequency_is_independent_of_r_l_lambda(steady_60):
    # The frequency regression uses only n_p: wrong R, L, lambda_m change nothing.
    s = steady_60
    p = EstimatorParams(method="frequency")
    a = estimate(s.t, s.i_ab, s.v_ab, MotorParams(), p).omega_hat
    b = estimate(s.t, s.i_ab, s.v_ab, MotorParams(L=1e-2, lambda_m=0.1, R=5.0), p).omega_hat
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("omega", [5.0, 20.0, 80.0])
def test_paper_exact_when_voltage_is_along_the_back_emf(motor, omega):
    t = np.arange(0, 3.0, 1e-3)
    i, v = aligned_signals(motor, omega, a_i=7.0, t=t)
    r = estimate(t, i, v, motor, EstimatorParams(method="paper", gain=500.0))
    assert r.omega_hat[-1] == pytest.approx(omega, rel=1e-9)


def test_paper_converges_exponentially_at_rate_k_phi2(motor):
    omega, k = 20.0, 3.0
    t = np.arange(0, 4.0, 1e-3)
    i, v = aligned_signals(motor, omega, a_i=5.0, t=t)
    r = estimate(t, i, v, motor, EstimatorParams(method="paper", gain=k))
    phi = r.phi[1:]
    assert np.ptp(phi) < 1e-9 * abs(phi).max()  # constant regressor in steady state
    err = np.abs(omega - r.omega_hat)
    sel = (t > 0.1) & (err > 1e-8)
    slope = np.polyfit(t[sel], np.log(err[sel]), 1)[0]
    assert slope == pytest.approx(-k * phi[0] ** 2, rel=1e-6)


def test_irregular_steps_follow_the_continuous_solution(motor):
    # With a constant regressor (34) is solved by omega + (omega0 - omega)
    # exp(-k phi^2 t) whatever the sampling instants.
    rng = np.random.default_rng(4)
    t = np.cumsum(rng.uniform(1e-4, 3e-3, 2000))
    omega, k, w0 = 15.0, 2.0, -3.0
    i, v = aligned_signals(motor, omega, a_i=4.0, t=t)
    r = estimate(t, i, v, motor, EstimatorParams(method="paper", gain=k, omega0=w0))
    phi2 = r.phi[1] ** 2
    # the noise floor is known after 32 second differences: the law starts there
    assert not r.excited[:33].any() and r.excited[33:].all()
    start = np.maximum(t - t[32], 0.0)
    expected = omega + (w0 - omega) * np.exp(-k * phi2 * start)
    np.testing.assert_allclose(r.omega_hat, expected, rtol=1e-10, atol=1e-10)


def test_frequency_at_jittered_stamps_stays_close(motor):
    rng = np.random.default_rng(5)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 5000))
    i, v = aligned_signals(motor, 20.0, a_i=4.0, t=t)
    r = estimate(t, i, v, motor, EstimatorParams(method="frequency", gain=20.0))
    assert r.omega_hat[-1] == pytest.approx(20.0, rel=1e-3)


def _loop(method, t, i_ab, v_ab, motor, p):
    assert method == "paper"
    return paper_loop(
        t, i_ab.tolist(), v_ab.tolist(), motor.L, motor.lambda_m, motor.n_p, p.law_gain(), p.omega0
    )


# the frequency methods' independent oracle is the C loop: test_tracking_oracle.py
@pytest.mark.parametrize("method", ["paper"])
def test_array_api_matches_independent_loop(motor, short_step, method):
    sc, s = short_step
    p = EstimatorParams(method=method, gain=sc.gain, omega0=1.5)
    r = estimate(s.t, s.i_ab, s.v_ab, motor, p)
    w, var, res, rejected = _loop(method, s.t, s.i_ab, s.v_ab, motor, p)
    np.testing.assert_allclose(r.omega_hat, w, rtol=1e-11, atol=1e-11)
    assert r.variance == pytest.approx(var, rel=1e-9)
    np.testing.assert_allclose(r.residual, res, rtol=1e-9, atol=1e-9)
    assert rejected == r.n_rejected == 0


# the frequency methods' independent oracle is the C loop: test_tracking_oracle.py
@pytest.mark.parametrize("method", ["paper"])
def test_array_api_matches_loop_on_bad_input(motor, short_step, method):
    _, s = short_step
    rng = np.random.default_rng(9)
    n = 4000
    t, i, v = s.t[:n].copy(), s.i_ab[:n].copy(), s.v_ab[:n].copy()
    bad = rng.choice(n, 200, replace=False)
    kinds = rng.integers(0, 5, 200)
    for k, kind in zip(bad, kinds):
        if kind == 0:
            i[k, 0] = np.nan
        elif kind == 1:
            v[k, 1] = np.inf
        elif kind == 2:
            i[k, 1] = 1e13  # out of range
        elif kind == 3:
            t[k] = t[k - 1]  # duplicate stamp
        else:
            i[k] = 0.0  # no excitation
    p = EstimatorParams(method=method)
    r = estimate(t, i, v, motor, p)
    w, var, _res, rejected = _loop(method, t, i, v, motor, p)
    np.testing.assert_allclose(r.omega_hat, w, rtol=1e-11, atol=1e-11)
    assert r.variance == pytest.approx(var, rel=1e-9)
    assert rejected == r.n_rejected > 100


@pytest.mark.parametrize("method", ["paper", "frequency"])
def test_streaming_equals_array(motor, short_step, method):
    _, s = short_step
    p = EstimatorParams(method=method)
    whole = estimate(s.t, s.i_ab, s.v_ab, motor, p).omega_hat
    est = make_estimator(motor, p)
    rng = np.random.default_rng(0)
    cuts = np.unique(np.concatenate(([0], rng.integers(0, len(s.t), 300), [len(s.t)])))
    parts = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        parts.append(est.update(s.t[a:b], s.i_ab[a:b], s.v_ab[a:b]).omega_hat)
    streamed = np.concatenate(parts)
    np.testing.assert_allclose(streamed, whole, rtol=1e-12, atol=1e-12)
    one = make_estimator(motor, p)
    ones = [one.update(s.t[k], s.i_ab[k], s.v_ab[k]).omega_hat[0] for k in range(3000)]
    np.testing.assert_allclose(ones, whole[:3000], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("method", names(has_angle=False))
def test_zero_current_is_counted_not_nan(motor, method):
    t = np.arange(100) * 1e-3
    z = np.zeros((100, 2))
    v = np.column_stack((np.full(100, 10.0), np.zeros(100)))
    est = make_estimator(motor, EstimatorParams(method=method, omega0=4.0))
    # the paper's regression needs the current; the frequency methods read the
    # voltage too, so for them only zero current and zero voltage is unexcited
    cases = ((z, v), (z, z)) if method.startswith("paper") else ((z, z),)
    for i_ab, v_ab in cases:
        est.reset()
        r = est.update(t, i_ab, v_ab)
        assert np.all(np.isfinite(r.omega_hat)) and np.all(r.omega_hat == 4.0)
        assert r.n_unexcited == 100 and r.n_rejected == 0
        assert np.all(np.isfinite(r.residual)) and np.all(np.isfinite(r.variance))


@pytest.mark.parametrize("method", names(kernel_step="frequency"))
def test_frequency_reads_a_standing_voltage_as_zero_speed(motor, method):
    # Zero current, a constant (non-rotating) voltage: the voltage alone says 0.
    t = np.arange(2000) * 1e-3
    v = np.column_stack((np.full(2000, 10.0), np.zeros(2000)))
    r = estimate(t, np.zeros((2000, 2)), v, motor, EstimatorParams(method=method, omega0=4.0))
    # the automatic bandwidth falls with the speed (min_bandwidth 2/s near zero):
    # from 4 rad/s the estimate decays towards 0, not at once
    assert r.n_excited == 2000 - 33 and abs(r.omega_hat[-1]) < 0.1 * 4.0


@pytest.mark.parametrize("method", ["paper", "frequency"])
def test_bad_samples_are_rejected_and_change_nothing(motor, short_step, method):
    _, s = short_step
    n = 3000
    t, i, v = s.t[:n].copy(), s.i_ab[:n].copy(), s.v_ab[:n].copy()
    clean = estimate(t, i, v, motor, EstimatorParams(method=method)).omega_hat
    # Insert NaN/inf samples, a duplicate stamp and a stamp from the past.
    at = [10, 500, 800, 1200, 2000]
    bad_t = np.insert(t, at, [np.nan, t[499], t[799], 0.0, t[2000]])
    bad_i = np.insert(i, at, [[1, 1], [np.inf, 0], [1, 1], [2, 2], [3, 3]], axis=0)
    bad_v = np.insert(v, at, [[1, 1], [1, 1], [1, 1], [2, 2], [np.nan, 1]], axis=0)
    r = estimate(bad_t, bad_i, bad_v, motor, EstimatorParams(method=method))
    assert r.n_nonfinite == 3  # nan stamp, inf current, nan voltage
    assert r.n_bad_stamp == 2  # the duplicate and the stamp from the past
    assert r.n_accepted + r.n_rejected == r.n_in
    assert np.all(np.isfinite(r.omega_hat))
    np.testing.assert_allclose(r.omega_hat[r.accepted], clean, rtol=1e-12, atol=1e-12)


def test_t600_early_sample_rejects_the_following_ones():
    # Documents the rule: a stamp must exceed every earlier accepted stamp.
    m = MotorParams()
    est = make_estimator(m, EstimatorParams())
    t = np.array([0.0, 1.0, 5.0, 2.0, 3.0, 6.0])
    r = est.update(t, np.ones((6, 2)), np.ones((6, 2)) * [1, -1])
    assert r.accepted.tolist() == [True, True, True, False, False, True]


def test_runtime_gain_change_keeps_estimate(motor, steady_60):
    s = steady_60
    est = make_estimator(motor, EstimatorParams(method="paper", gain=20.0))
    est.update(s.t[:5000], s.i_ab[:5000], s.v_ab[:5000])
    w = est.omega_hat
    est.set_params(EstimatorParams(method="paper", gain=200.0))
    r = est.update(s.t[5000:5001], s.i_ab[5000:5001], s.v_ab[5000:5001])
    # one exact step of (34) with the new gain, from the kept estimate
    i1, i2 = s.i_ab[5000]
    v1, v2 = s.v_ab[5000]
    a_i, a_v = np.hypot(i1, i2), np.hypot(v1, v2)
    psi = (i2 * v1 - i1 * v2) / a_i
    phi = motor.n_p * (motor.lambda_m * psi / a_v - motor.L * a_i)
    dt = s.t[5000] - s.t[4999]
    expected = w + (1 - np.exp(-200.0 * phi * phi * dt)) * (psi / phi - w)
    assert r.omega_hat[0] == pytest.approx(expected, rel=1e-12)
    assert abs(r.omega_hat[0] - w) < 1e-3  # the estimate is kept: a small step


def test_linear_recurrence_matches_loop():
    rng = np.random.default_rng(2)
    for n in (0, 1, 7, 64, 65, 1000, 12345):
        a = rng.uniform(0, 1, n)
        b = rng.normal(size=n) + 1j * rng.normal(size=n)
        x0 = 0.5 - 0.25j
        ref, x = [], x0
        for ak, bk in zip(a, b):
            x = ak * x + bk
            ref.append(x)
        np.testing.assert_allclose(
            linear_recurrence(a, b, x0), np.array(ref, complex), rtol=1e-12, atol=1e-12
        )
