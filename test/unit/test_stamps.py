"""Outlier stamps, confirmed new time bases, restarts and loops: one rule, live and offline."""

from __future__ import annotations

import numpy as np
import pytest
from sensorless_speed.estimators import estimate
from sensorless_speed.params import DriveParams, EstimatorParams, MotorParams
from sensorless_speed.scenarios import constant
from sensorless_speed.session import EstimationSession
from sensorless_speed.simulate import simulate
from sensorless_speed.stamps import StampGuard

MS = 1_000_000


def test_guard_flags_jumps_but_not_order_errors():
    g = StampGuard(reset_jump_ns=500 * MS, confirm=3)
    ns = np.arange(100, dtype=np.int64) * MS
    ns[10] = 0  # back to zero: beyond reset_jump (10 ms back is not: a duplicate-like step)
    ns[20] = (2**31 - 1) * 10**9  # wrapped clock
    ns[30] = ns[29]  # duplicate: the estimator's to reject
    ns[40] = ns[40] + 200 * MS  # 200 ms ahead: beyond 20 nominal periods once known
    out, events = g.classify(ns[:5])
    assert not out.any() and not events
    out, events = g.classify(ns[5:], nominal_ns=1e6)
    assert np.flatnonzero(out).tolist() == [15, 35]  # indices 20 and 40 of the whole
    assert not events


def test_a_restart_is_confirmed_then_resets_once():
    g = StampGuard(reset_jump_ns=500 * MS, confirm=3)
    ns = np.concatenate((np.arange(1000), np.arange(1000))).astype(np.int64) * MS
    out, events = g.classify(ns, nominal_ns=1e6)
    assert np.flatnonzero(out).tolist() == [1000, 1001]  # the first confirm - 1 samples
    assert len(events) == 1 and events[0].index == 1002 and events[0].reset
    assert events[0].jump_s == pytest.approx(-0.999)


def test_a_forward_gap_is_confirmed_without_reset():
    g = StampGuard(reset_jump_ns=500 * MS, confirm=3)
    ns = np.concatenate((np.arange(100), 300 + np.arange(100))).astype(np.int64) * MS
    out, events = g.classify(ns, nominal_ns=1e6)
    assert out.sum() == 2 and len(events) == 1 and not events[0].reset


def _record(duration=4.0, fs=1000.0):
    s = simulate(constant(xi0=60.0, duration=duration), MotorParams(), DriveParams(), fs)
    ns = np.rint(s.t * 1e9).astype(np.int64)
    return s, ns


def test_restarted_stamps_give_every_estimate_and_one_reset():
    # The bug of issue 15: 4002 samples whose stamps restart halfway gave 2001.
    s, ns = _record(duration=2.0)
    n = ns.shape[0]
    both = np.concatenate((ns, ns))
    i = np.vstack((s.i_ab, s.i_ab))
    v = np.vstack((s.v_ab, s.v_ab))
    p = EstimatorParams(method="frequency")
    sess = EstimationSession(MotorParams(), p)
    out = sess.process(both, i, v)
    assert out.batch.omega_hat.shape == (2 * n,) and sess.resets == 1
    assert sess.reset_at == [n + 2] and sess.stamps_outlier == 2
    # the first run equals a fresh estimator over it; the second, one started at
    # its third sample (the first two only confirm the new time base)
    first = estimate(s.t, s.i_ab, s.v_ab, MotorParams(), p).omega_hat
    np.testing.assert_allclose(out.batch.omega_hat[:n], first, rtol=1e-12, atol=1e-12)
    second = estimate(s.t[2:], s.i_ab[2:], s.v_ab[2:], MotorParams(), p).omega_hat
    np.testing.assert_allclose(out.batch.omega_hat[n + 2 :], second, rtol=1e-12, atol=1e-12)
    # live, in groups of 50 as the node sees them: the same
    live = EstimationSession(MotorParams(), p)
    parts = [
        live.process(both[a : a + 50], i[a : a + 50], v[a : a + 50]).batch.omega_hat
        for a in range(0, 2 * n, 50)
    ]
    np.testing.assert_allclose(np.concatenate(parts), out.batch.omega_hat, rtol=1e-12, atol=1e-12)


def test_a_looped_playback_resets_once_per_loop():
    s, ns = _record(duration=1.0)
    loops = 4
    sess = EstimationSession(MotorParams(), EstimatorParams(method="frequency"))
    out = sess.process(np.tile(ns, loops), np.tile(s.i_ab, (loops, 1)), np.tile(s.v_ab, (loops, 1)))
    assert sess.resets == loops - 1
    assert out.batch.omega_hat.shape == (loops * ns.shape[0],)


@pytest.mark.parametrize("method", ["frequency", "frequency_rls", "paper", "flux_pll"])
def test_two_percent_corrupted_stamps_leave_the_estimate_as_clean(method):
    s, ns = _record(duration=6.0)
    ns = ns + 1000 * 10**9  # a drive's clock: stamps far from zero
    p = EstimatorParams(method=method)
    clean = EstimationSession(MotorParams(), p).process(ns, s.i_ab, s.v_ab).batch.omega_hat
    rng = np.random.default_rng(7)
    bad = ns.copy()
    # isolated positions (never two in a row), after the first sample
    pos = np.sort(
        rng.choice(np.arange(1, ns.shape[0] - 1, 2), int(0.02 * ns.shape[0]), replace=False)
    )
    kinds = rng.integers(0, 3, pos.shape[0])
    bad[pos[kinds == 0]] = 0  # sec = 0
    bad[pos[kinds == 1]] = (2**31 - 1) * 10**9  # sec = 2^31 - 1
    bad[pos[kinds == 2]] = ns[pos[kinds == 2] - 1]  # duplicate of the previous stamp
    sess = EstimationSession(MotorParams(), p)
    got = np.concatenate(
        [
            sess.process(bad[a : a + 20], s.i_ab[a : a + 20], s.v_ab[a : a + 20]).batch.omega_hat
            for a in range(0, ns.shape[0], 20)
        ]
    )
    assert sess.resets == 0
    assert sess.stamps_outlier == int(np.count_nonzero(kinds < 2))
    assert sess.stamps_bad == int(np.count_nonzero(kinds == 2))
    assert sess.samples_in == ns.shape[0] == sess.samples_used + sess.samples_rejected
    assert np.all(np.isfinite(got))
    assert got[-1] == pytest.approx(clean[-1], rel=5e-3)


@pytest.mark.parametrize("size", [1, 7, 1000])
def test_a_confirmed_gap_counts_exactly_the_samples_that_never_came(size):
    # 60 samples lost in a 1 kHz stream: whatever the grouping, in + missing = sent
    ns = np.concatenate((np.arange(500), np.arange(560, 1000))).astype(np.int64) * MS
    t = ns / 1e9
    i = 5.0 * np.column_stack((np.cos(60 * t), np.sin(60 * t)))
    v = 24.0 * np.column_stack((-np.sin(60 * t), np.cos(60 * t)))
    s = EstimationSession(MotorParams(), EstimatorParams(method="frequency"))
    for a in range(0, ns.shape[0], size):
        s.process(ns[a : a + size], i[a : a + size], v[a : a + size])
    assert s.samples_in == 940 and s.samples_missing == 60 and s.resets == 0
    # grouped as a live node sees it, the gap is confirmed by 3 samples (2 outliers)
    assert s.stamps_outlier == (2 if size < 1000 else 0)
