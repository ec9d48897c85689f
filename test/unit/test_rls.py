"""RLS methods: closed forms, an explicit weighted least-squares sum, no wind-up."""

import numpy as np
import pytest
from sensorless_speed.estimators import estimate, make_estimator
from sensorless_speed.methods import names
from sensorless_speed.params import EstimatorParams, MotorParams
from sensorless_speed.regression import paper_regression, paper_steady_state_estimate
from synthetic import aligned_signals


def test_paper_rls_settles_at_the_paper_closed_form(motor, steady_60):
    s = steady_60
    r = estimate(s.t, s.i_ab, s.v_ab, motor, EstimatorParams(method="paper_rls"))
    tail = s.t > 9.0
    expected = paper_steady_state_estimate(s.i_ab[tail], s.v_ab[tail], motor)
    np.testing.assert_allclose(r.omega_hat[tail], expected, rtol=1e-7)


def test_frequency_rls_settles_at_omega_whatever_the_motor_parameters(steady_60, short_step):
    for s in (steady_60, short_step[1]):
        for m in (MotorParams(), MotorParams(L=1e-2, lambda_m=0.2, R=2.0)):
            r = estimate(s.t, s.i_ab, s.v_ab, m, EstimatorParams(method="frequency_rls"))
            tail = s.t > s.t[-1] - 1.0
            rel = np.abs(r.omega_hat[tail] - s.omega[tail]) / s.omega[tail]
            assert rel.max() < 1e-4


def test_rls_equals_explicit_weighted_least_squares(motor):
    # theta_k = (d0 w0 e^{-T_k} + sum_j e^{-(t_k - t_j)/tau} w_j psi_j / phi_j) /
    #           (d0 e^{-T_k} + sum_j e^{-(t_k - t_j)/tau} w_j), every sample excited,
    # w_j = phi_j^2 / S_j with S the geometric running mean of phi^2 (tau / 4).
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(5e-4, 2e-3, 400))
    i, v = aligned_signals(motor, 12.0, a_i=5.0, t=t)
    v = v + rng.normal(0, 2.0, v.shape)  # make psi/phi vary from sample to sample
    p = EstimatorParams(method="paper_rls", forgetting_tau=0.05, rls_prior=0.3, omega0=4.0)
    r = estimate(t, i, v, motor, p)
    psi, phi = paper_regression(i[:, 0], i[:, 1], v[:, 0], v[:, 1], motor)
    # the noise floors are known after 32 second differences: samples 33 on
    first = 33
    assert not r.excited[:first].any() and r.excited[first:].all()
    assert (r.omega_hat[:first] == p.omega0).all()
    t, psi, phi = t[first - 1 :], psi[first - 1 :], phi[first - 1 :]
    dt = np.diff(t, prepend=t[0])
    decay_to_end = np.cumsum(dt)  # time since the last held sample
    log_s, s_list = None, []
    for k in range(1, len(t)):  # S written out as its own loop
        b = np.exp(-dt[k] / (0.25 * p.rls_memory()))
        lp = np.log(phi[k] ** 2)
        log_s = lp if log_s is None else b * log_s + (1 - b) * lp
        s_list.append(np.exp(log_s))
    ls_w = np.concatenate(([0.0], phi[1:] ** 2 / np.array(s_list)))
    for k in (1, 10, 199, 360):
        w = np.exp(-(decay_to_end[k] - decay_to_end[: k + 1]) / p.rls_memory())
        w = w * ls_w[: k + 1]
        prior = p.rls_prior * np.exp(-decay_to_end[k] / p.rls_memory())
        num = prior * p.omega0 + np.sum(w[1:] * psi[1 : k + 1] / phi[1 : k + 1])
        den = prior + np.sum(w)
        assert r.omega_hat[k + first - 1] == pytest.approx(num / den, rel=1e-10)


# frequency_rls is now the weighted line fit of tracking.py (no covariance P).
@pytest.mark.parametrize("method", ["paper_rls"])
def test_no_wind_up_without_excitation(motor, steady_60, method):
    s = steady_60
    est = make_estimator(motor, EstimatorParams(method=method))
    est.update(s.t[:5000], s.i_ab[:5000], s.v_ab[:5000])
    p_before, w_before = est.covariance, est.omega_hat
    t_gap = s.t[4999] + np.arange(1, 10001) * 1e-3  # 10 s without current
    # frequency_rls also reads the voltage: without excitation means without both
    v_gap = np.zeros((10000, 2)) if method == "frequency_rls" else s.v_ab[:10000]
    est.update(t_gap[:1000], np.zeros((1000, 2)), v_gap[:1000])
    p_1s = est.covariance  # the filtered signals of frequency_rls fade in ~0.2 s
    est.update(t_gap[1000:], np.zeros((9000, 2)), v_gap[1000:10000])
    assert est.covariance == p_1s < 10 * p_before  # stops growing: no wind-up
    later = s.t[5000:6000] + 10.0
    r = est.update(later, s.i_ab[5000:6000], s.v_ab[5000:6000])
    assert abs(r.omega_hat[0] - w_before) < 0.05 * abs(w_before)


@pytest.mark.parametrize("method", names(rls=True))
def test_rls_streaming_equals_array(motor, short_step, method):
    _, s = short_step
    p = EstimatorParams(method=method)
    whole = estimate(s.t, s.i_ab, s.v_ab, motor, p).omega_hat
    est = make_estimator(motor, p)
    parts = [
        est.update(s.t[a : a + 777], s.i_ab[a : a + 777], s.v_ab[a : a + 777]).omega_hat
        for a in range(0, len(s.t), 777)
    ]
    np.testing.assert_allclose(np.concatenate(parts), whole, rtol=1e-12, atol=1e-12)
