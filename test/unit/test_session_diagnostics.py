"""The session's diagnostics levels: low excitation and high residual WARN, with the
numbers that triggered them; counters from what the test put in."""

from __future__ import annotations

import numpy as np
import pytest
from sensorless_speed.params import EstimatorParams, MotorParams
from sensorless_speed.session import EstimationSession

MS = 1_000_000


def _rotating(n, amp_i=5.0, amp_v=24.0, w_e=60.0):
    t = np.arange(n) * 1e-3
    i = amp_i * np.column_stack((np.cos(w_e * t), np.sin(w_e * t)))
    v = amp_v * np.column_stack((-np.sin(w_e * t), np.cos(w_e * t)))
    return np.arange(n, dtype=np.int64) * MS, i, v


def test_good_input_is_ok():
    s = EstimationSession(MotorParams(), EstimatorParams(method="frequency"))
    ns, i, v = _rotating(4000)
    s.process(ns[:2000], i[:2000], v[:2000])
    level, text, values = s.snapshot(1.0, 0.0)  # start-up: converging
    assert values["excitation"] == (2000 - 33) / 2000  # all but the noise warm-up
    s.process(ns[2000:], i[2000:], v[2000:])
    level, text, values = s.snapshot(1.0, 0.0)
    assert (level, text) == (0, "converged and excited")
    assert values["excitation"] == 1.0 and values["residual_relative"] < 1e-6


def test_signals_in_their_noise_warn_low_excitation_and_hold():
    s = EstimationSession(MotorParams(), EstimatorParams(method="frequency", omega0=3.0))
    ns, i, v = _rotating(1000)
    s.process(ns, i, v)
    s.snapshot(1.0, 0.0)
    w = s.estimator.omega_hat
    rng = np.random.default_rng(0)
    noise = 1e-3 * rng.standard_normal((1000, 4))
    s.process(ns + 1000 * MS, noise[:, :2], noise[:, 2:])  # an idle drive without voltage
    level, text, values = s.snapshot(1.0, 0.0)
    assert level == 1 and "low excitation: estimate held" in text
    assert values["excitation"] < 0.01
    assert abs(s.estimator.omega_hat - w) < 1e-3 * abs(w)


def test_a_regression_that_does_not_fit_warns_high_residual():
    # a voltage amplitude modulated at 5 Hz: psi/phi swings faster than (34) follows
    s = EstimationSession(MotorParams(), EstimatorParams(method="paper"))
    ns, i, v = _rotating(3000)
    t = ns / 1e9
    v = v * (1 + 0.5 * np.sin(2 * np.pi * 5 * t))[:, None]
    s.process(ns, i, v)
    level, text, values = s.snapshot(1.0, 0.0)
    assert level == 1 and "high residual" in text
    assert values["residual_relative"] > 0.05


def test_counters_are_what_went_in():
    s = EstimationSession(MotorParams(), EstimatorParams(method="frequency"))
    ns, i, v = _rotating(1000)
    i[[100, 200, 300]] = np.nan  # 3 non-finite
    v[400] = 1e13  # 1 out of range
    ns[500] = ns[499]  # 1 duplicate stamp
    ns[700] = 0  # 1 outlier (back to zero from 0.7 s: beyond reset_jump? no: 0.7 s > 0.5 s)
    s.process(ns, i, v)
    assert s.samples_in == 1000
    assert (s.samples_nonfinite, s.stamps_bad, s.stamps_outlier) == (4, 1, 1)
    assert s.samples_used == 1000 - 6


@pytest.mark.parametrize("method", ["frequency", "paper", "flux_pll"])
def test_emit_hands_out_the_estimate_before_the_bookkeeping_and_equals_the_output(method):
    """The live node publishes from ``emit``: the same stamp, omega_hat and variance
    the Output carries, given before the counters move; a group split by a reset
    emits nothing (its Output is published instead)."""
    rng = np.random.default_rng(3)
    ns, i, v = _rotating(3000)
    i = i + 0.05 * rng.standard_normal(i.shape)
    i[[5, 700, 701]] = np.nan  # rejected samples
    ns = ns.copy()
    ns[1500:] -= 10_000 * MS  # a restart: confirmed after 3 samples, one reset
    plain = EstimationSession(MotorParams(), EstimatorParams(method=method))
    s = EstimationSession(MotorParams(), EstimatorParams(method=method))
    got: list[tuple] = []

    def emit(stamp, omega, var):
        got.append((stamp, omega, var, s.samples_in))

    # random groups, one of them [1400, 1510) with the restart in its middle
    edges = [0]
    while edges[-1] < 3000:
        nxt = min(3000, edges[-1] + int(rng.integers(1, 40)))
        if edges[-1] < 1400 < nxt:
            nxt = 1400
        edges.append(1510 if edges[-1] == 1400 else nxt)
    emitted = 0
    for a, b in zip(edges[:-1], edges[1:]):
        ref = plain.process(ns[a:b], i[a:b], v[a:b], 0)
        before, n_got, resets = s.samples_in, len(got), s.resets
        out = s.process(ns[a:b], i[a:b], v[a:b], 0, emit=emit)
        # emitting changes nothing: the same output as a session without it
        assert (out.stamp_ns, out.omega_hat, out.variance) == (
            ref.stamp_ns,
            ref.omega_hat,
            ref.variance,
        )
        np.testing.assert_array_equal(out.batch.omega_hat, ref.batch.omega_hat)
        split = (a, b) == (1400, 1510)
        assert (s.resets > resets) == split
        assert out.emitted == (not split and out.stamp_ns is not None), (a, b)
        if out.emitted:
            emitted += 1
            assert len(got) == n_got + 1
            stamp, omega, var, counted = got[-1]
            assert (stamp, omega, var) == (out.stamp_ns, out.omega_hat, out.variance)
            assert counted == before  # before the session counted the group
        else:
            assert len(got) == n_got
    assert s.resets == plain.resets == 1
    assert emitted == len(edges) - 2  # every group but the split one
    assert s.samples_in == plain.samples_in == 3000
