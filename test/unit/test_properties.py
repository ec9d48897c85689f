"""Property-based tests (hypothesis): arbitrary input never raises, never gives NaN out,
and the counters add up."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sensorless_speed.estimators import ESTIMATORS, make_estimator
from sensorless_speed.params import EstimatorParams, MotorParams
from sensorless_speed.session import EstimationSession

ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True, width=64)
WILD = st.one_of(
    ANY_FLOAT,
    st.sampled_from([0.0, -0.0, 1e308, -1e308, 5e-324, 1e-300, float("nan"), float("inf")]),
)
STAMP = st.one_of(ANY_FLOAT, st.floats(0, 1e3), st.sampled_from([0.0, 1.0, 1.0, 2e9]))


@st.composite
def batches(draw, max_n=40):
    n = draw(st.integers(0, max_n))
    t = np.array(draw(st.lists(STAMP, min_size=n, max_size=n)), dtype=float)
    iv = np.array(draw(st.lists(WILD, min_size=4 * n, max_size=4 * n)), dtype=float)
    return t, iv.reshape(n, 4)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    method=st.sampled_from(list(ESTIMATORS)),
    calls=st.lists(batches(), min_size=1, max_size=5),
)
def test_core_streaming_never_raises_nor_returns_nan(method, calls):
    est = make_estimator(MotorParams(), EstimatorParams(method=method))
    total = 0
    for t, iv in calls:
        with np.errstate(over="raise", invalid="raise", divide="raise"):  # nor any warning
            r = est.update(t, iv[:, :2], iv[:, 2:])
        assert r.omega_hat.shape == t.shape
        assert np.all(np.isfinite(r.omega_hat)) and np.isfinite(r.variance)
        assert np.all(np.isfinite(r.residual[r.accepted]) | ~r.excited[r.accepted])
        assert r.n_accepted + r.n_nonfinite + r.n_bad_stamp == r.n_in
        assert r.n_excited <= r.n_accepted
        total += r.n_in
    c = est.counters
    assert c.samples_in == total == c.accepted + c.nonfinite + c.bad_stamp
    assert np.isfinite(est.omega_hat)


@st.composite
def stamped(draw, max_n=40):
    n = draw(st.integers(0, max_n))
    ns = np.array(
        draw(st.lists(st.integers(-(2**62), 2**62), min_size=n, max_size=n)), dtype=np.int64
    )
    iv = np.array(draw(st.lists(WILD, min_size=4 * n, max_size=4 * n)), dtype=float)
    return ns, iv.reshape(n, 4)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    method=st.sampled_from(list(ESTIMATORS)),
    calls=st.lists(stamped(), min_size=1, max_size=5),
    halves=st.lists(st.tuples(st.sampled_from("iv"), st.integers(0, 50), WILD, WILD), max_size=60),
)
def test_session_counters_add_up(method, calls, halves):
    s = EstimationSession(MotorParams(), EstimatorParams(method=method), pair_capacity=8)
    for ns, iv in calls:
        out = s.process(ns, iv[:, :2], iv[:, 2:], now_ns=0)
        if out is not None:
            assert np.isfinite(out.omega_hat)
    for stream, ns, x, y in halves:
        s.add_half(stream, ns * 1_000_000, x, y)
        s.flush()
    assert s.samples_in == s.samples_used + s.samples_rejected
    assert s.samples_rejected == s.samples_nonfinite + s.stamps_bad + s.stamps_outlier
    assert min(s.samples_nonfinite, s.stamps_bad, s.stamps_outlier) >= 0
    assert s.pairer.pending <= 16
    level, text, values = s.snapshot(1.0, 0.0)
    assert level in (0, 1, 2, 3) and text and "\n" not in text
    assert values["samples_in"] == s.samples_in


def test_session_counts_missing_samples_from_gaps():
    # 1 % of a 1 kHz stream lost, in groups of any size: every loss is counted
    # (losses only lengthen steps, so the nominal period stays 1 ms).
    rng = np.random.default_rng(0)
    k = np.arange(12000)
    keep = rng.random(k.shape[0]) > 0.01
    keep[0] = keep[-1] = True  # a loss at either end cannot be seen
    ns = (k * 1_000_000)[keep]
    for size in (1, 37, 5000):
        s = EstimationSession(MotorParams(), EstimatorParams())
        for a in range(0, ns.shape[0], size):
            part = ns[a : a + size]
            s.process(
                part,
                np.tile([3.0, 4.0], (part.shape[0], 1)),
                np.tile([1.0, -2.0], (part.shape[0], 1)),
            )
        assert s.samples_in + s.samples_missing == k.shape[0]
        assert s.samples_missing == int(np.count_nonzero(~keep))


@st.composite
def clean_stream_with_outliers(draw):
    """A clean 1 kHz stream with isolated outlier stamps at drawn positions."""
    n = draw(st.integers(50, 400))
    pos = sorted(set(draw(st.lists(st.integers(10, n - 1), max_size=8))))
    pos = [p for k, p in enumerate(pos) if k == 0 or p - pos[k - 1] >= 2]  # isolated
    kinds = draw(
        st.lists(
            st.sampled_from(["zero", "max", "ahead", "back"]), min_size=len(pos), max_size=len(pos)
        )
    )
    ns = np.arange(n, dtype=np.int64) * 1_000_000 + 10**12
    for p, kind in zip(pos, kinds):
        ns[p] = {
            "zero": 0,
            "max": (2**31 - 1) * 10**9,
            "ahead": ns[p] + 7 * 10**9,
            "back": ns[p] - 10**10,
        }[kind]
    cuts = sorted(set(draw(st.lists(st.integers(1, n - 1), max_size=6))))
    return ns, pos, cuts


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(method=st.sampled_from(list(ESTIMATORS)), case=clean_stream_with_outliers())
def test_isolated_outlier_stamps_are_counted_exactly_and_never_reset(method, case):
    ns, pos, cuts = case
    t = np.arange(ns.shape[0]) * 1e-3
    i = np.column_stack((np.cos(60 * t), np.sin(60 * t))) * 5.0
    v = np.column_stack((-np.sin(60 * t), np.cos(60 * t))) * 24.0
    s = EstimationSession(MotorParams(), EstimatorParams(method=method))
    outs = []
    for a, b in zip([0, *cuts], [*cuts, ns.shape[0]]):
        out = s.process(ns[a:b], i[a:b], v[a:b], now_ns=0)
        outs.append(out.batch.omega_hat)
        assert np.all(np.isfinite(out.batch.omega_hat)) and out.batch.n_in == b - a
    assert s.stamps_outlier == len(pos) and s.resets == 0
    assert s.samples_used == ns.shape[0] - len(pos)
    # the same stream in one call gives the same estimates (live == offline)
    whole = EstimationSession(MotorParams(), EstimatorParams(method=method))
    np.testing.assert_allclose(
        np.concatenate(outs), whole.process(ns, i, v).batch.omega_hat, rtol=1e-12, atol=1e-12
    )
