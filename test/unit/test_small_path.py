"""The per-sample float path and the compiled kernel equal the numpy array path (issue 13).

Two estimators of the same method get the same samples in the same random
groups (1 to SMALL = 24 for the float path, 1 to 200 for the kernel); the
reference is forced onto the numpy array path (``small_path = kernel = False``).
Estimates, masks, counters and the state carried between calls must agree to
1e-12, on clean data of two motors (paper Table 1 and the salient 2.2-kW IPM),
with noise, and with bad input (NaN, inf, huge values, repeated and reversed
stamps) mixed in.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sensorless_speed.estimators import ESTIMATORS, make_estimator
from sensorless_speed.estimators.base import SMALL
from sensorless_speed.motors import IPM_2K2, TABLE_1
from sensorless_speed.params import EstimatorParams
from sensorless_speed.session import EstimationSession

from sensorless_speed import kernels, stamps

RTOL = 1e-12


def _signals(n: int, motor, seed: int, noise: float):
    """A rotating current and voltage at 40 rad/s electrical, with white noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    th = 40.0 * t
    i_ab = 3.0 * np.column_stack((np.cos(th), np.sin(th)))
    v_ab = 40.0 * motor.lambda_m * np.column_stack((-np.sin(th + 0.2), np.cos(th + 0.2)))
    i_ab += noise * rng.standard_normal(i_ab.shape)
    v_ab += noise * 10 * rng.standard_normal(v_ab.shape)
    return t, i_ab, v_ab


def _spoil(t, i_ab, v_ab, seed: int):
    """Bad input at 3 % of the samples: NaN, inf, 1e13, a repeated or earlier stamp."""
    rng = np.random.default_rng(seed)
    t, i_ab, v_ab = t.copy(), i_ab.copy(), v_ab.copy()
    for k in rng.choice(t.shape[0], t.shape[0] // 33, replace=False):
        kind = k % 5
        if kind == 0:
            i_ab[k, 0] = np.nan
        elif kind == 1:
            v_ab[k, 1] = np.inf
        elif kind == 2:
            i_ab[k, 1] = 1e13
        elif kind == 3 and k:
            t[k] = t[k - 1]
        elif k > 5:
            t[k] = t[k - 5]
    return t, i_ab, v_ab


def _close(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    with np.errstate(all="ignore"):
        near = np.abs(a - b) <= RTOL * np.maximum(1.0, np.abs(b))
    return bool(np.all((a == b) | near | (np.isnan(a) & np.isnan(b))))


PATHS = ["small", "kernel"]


def _run_both(method, motor, t, i_ab, v_ab, seed, path="small"):
    params = EstimatorParams().with_method(method)
    fast, ref = make_estimator(motor, params), make_estimator(motor, params)
    ref.small_path = ref.kernel = False
    if path == "kernel":
        if not kernels.enabled():
            pytest.skip("numba is not installed")
        fast.small_path = False  # every group through the kernel, of any size
    else:
        fast.kernel = False
    fast.track_variance = ref.track_variance = True
    rng = np.random.default_rng(seed)
    largest = SMALL if path == "small" else 200
    k = 0
    while k < t.shape[0]:
        g = int(rng.integers(1, largest + 1))
        sl = slice(k, k + g)
        a = fast.update(t[sl], i_ab[sl], v_ab[sl])
        b = ref.update(t[sl], i_ab[sl], v_ab[sl])
        assert np.array_equal(a.accepted, b.accepted) and np.array_equal(a.excited, b.excited)
        assert (a.n_nonfinite, a.n_bad_stamp, a.n_excited) == (
            b.n_nonfinite,
            b.n_bad_stamp,
            b.n_excited,
        )
        for x, y in ((a.omega_hat, b.omega_hat), (a.psi, b.psi), (a.phi, b.phi)):
            assert _close(x, y), (method, k, x, y)
        assert _close(a.variance_series, b.variance_series)
        assert _close(a.variance, b.variance)
        k += g
    assert fast.counters == ref.counters
    assert _close(fast.omega_hat, ref.omega_hat) and fast.last_t == ref.last_t
    return fast, ref


@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("method", list(ESTIMATORS))
@pytest.mark.parametrize("motor", [TABLE_1, IPM_2K2], ids=["table1", "ipm"])
@pytest.mark.parametrize("spoiled", [False, True], ids=["clean", "bad_input"])
def test_small_groups_and_kernel_equal_the_array_path(path, method, motor, spoiled):
    t, i_ab, v_ab = _signals(3000, motor, seed=1, noise=0.01)
    if spoiled:
        t, i_ab, v_ab = _spoil(t, i_ab, v_ab, seed=2)
    fast, _ = _run_both(method, motor, t, i_ab, v_ab, seed=3, path=path)
    if not spoiled and method.startswith("frequency"):  # and it estimated something real
        assert abs(fast.omega_hat - 40.0 / motor.n_p) < 0.05 * 40.0 / motor.n_p


WILD = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.sampled_from([0.0, -0.0, 1e308, 5e-324, 1e-300, 1e11, float("nan")]),
)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    method=st.sampled_from(list(ESTIMATORS)),
    n=st.integers(1, 60),
    path=st.sampled_from(PATHS),
    data=st.data(),
)
def test_arbitrary_input_equal_on_every_path(method, n, path, data):
    t = np.array(
        data.draw(st.lists(st.one_of(st.floats(0, 10), WILD), min_size=n, max_size=n)), dtype=float
    )
    iv = np.array(data.draw(st.lists(WILD, min_size=4 * n, max_size=4 * n)), dtype=float)
    iv = iv.reshape(n, 4)
    with np.errstate(all="ignore"):
        _run_both(method, TABLE_1, t, iv[:, :2], iv[:, 2:], seed=n, path=path)


@pytest.mark.parametrize("method", ["paper", "frequency_rls"])
def test_session_counts_and_estimates_the_same_on_both_paths(method, monkeypatch):
    motor = TABLE_1
    t, i_ab, v_ab = _spoil(*_signals(2000, motor, seed=4, noise=0.01), seed=5)
    ns = np.round(t * 1e9).astype(np.int64) + 10**12
    ns[700:] += 3 * 10**9  # a restart-sized jump: one reset on both paths
    params = EstimatorParams().with_method(method)
    fast, ref = EstimationSession(motor, params), EstimationSession(motor, params)
    ref.estimator.small_path = ref.estimator.kernel = False
    for k in range(0, 2000, 3):
        a = fast.process(ns[k : k + 3], i_ab[k : k + 3], v_ab[k : k + 3])
        # the reference: every numpy path of the session and the estimator
        monkeypatch.setattr(stamps, "SMALL_GROUP", 0)
        b = ref.process(ns[k : k + 3], i_ab[k : k + 3], v_ab[k : k + 3])
        monkeypatch.setattr(stamps, "SMALL_GROUP", 24)
        assert (a is None) == (b is None)
        if a is not None:
            assert _close(a.omega_hat, b.omega_hat) and a.stamp_ns == b.stamp_ns
    for key in (
        "samples_in",
        "samples_used",
        "samples_rejected",
        "samples_missing",
        "stamps_bad",
        "stamps_outlier",
        "samples_nonfinite",
        "resets",
    ):
        assert getattr(fast, key) == getattr(ref, key), key
    assert fast.resets == 1


@pytest.fixture(scope="module")
def ipm_pwm_run():
    """The salient 2.2-kW IPM under FOC with PWM, dead time and ADC quantisation: idle
    at almost zero current, a load step, a speed step (config/foc_idle_load_step_ipm)."""
    from test_excitation import _foc_case

    s, motor = _foc_case("foc_idle_load_step_ipm")
    n = min(s.t.shape[0], 12000)  # idle and the load step
    return s.t[:n], s.i_ab[:n], s.v_ab[:n], motor


@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("method", list(ESTIMATORS))
def test_small_groups_and_kernel_equal_the_array_path_on_a_pwm_drive(ipm_pwm_run, method, path):
    t, i_ab, v_ab, motor = ipm_pwm_run
    fast, _ = _run_both(method, motor, t, i_ab, v_ab, seed=7, path=path)
    # the idle period left samples unexcited on both paths alike (checked per group)
    assert fast.counters.unexcited > 0 or method == "flux_pll"
