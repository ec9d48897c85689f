"""The streaming validator's pieces against their whole-array counterparts.

- summarize_chunks (four chunked passes) == summarize (whole arrays), to 1e-12,
  on records with restarts of t, change times inside and outside, no truth;
- Columns spilled to disk == in memory; searchsorted without reading whole;
- TruthStore's runs == the runs of the whole stamp sequence;
- validate_stream: spilled == in memory, equal whatever the chunking of the
  input, and its truth interpolation == np.interp over the whole run.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sensorless_speed.columns import Columns
from sensorless_speed.metrics import summarize, summarize_chunks
from sensorless_speed.params import EstimatorParams, MotorParams
from synthetic import aligned_signals

from sensorless_speed import validation as val


def _passes(t, w, om, phi, size):
    def it():
        for a in range(0, t.shape[0], size):
            sl = slice(a, a + size)
            yield t[sl], w[sl], None if om is None else om[sl], None if phi is None else phi[sl]

    return it


def _same(m1, m2):
    a, b = m1.as_dict(), m2.as_dict()
    assert a.keys() == b.keys()
    for k in a:
        x, y = a[k], b[k]
        if isinstance(x, list):
            assert len(x) == len(y), k
            for p, q in zip(x, y):
                assert (p is None and q is None) or p == pytest.approx(q, rel=1e-12, abs=1e-12), k
        elif x is None or y is None:
            assert x is None and y is None, k
        else:
            assert x == pytest.approx(y, rel=1e-12, abs=1e-12), k


@settings(max_examples=150, deadline=None)
@given(
    n=st.integers(1, 3000),
    size=st.integers(1, 700),
    seed=st.integers(0, 2**31),
    truth=st.booleans(),
    phi=st.booleans(),
    jitter=st.booleans(),
)
def test_chunked_metrics_equal_whole_array_metrics(n, size, seed, truth, phi, jitter):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    if jitter:  # out-of-order and repeated stamps, as rejected outliers leave them
        t = t + rng.choice([0.0, 0.0, 0.0, -0.3, 0.2], n)
    # an estimate converging to 20 with noise; the truth a step
    w = 20.0 * (1 - np.exp(-t / 0.3)) + rng.normal(0, 0.05, n)
    om = np.where(t > 1.0, 20.0, 18.0) if truth else None
    p = rng.normal(0, 1, n) if phi else None
    changes = sorted(rng.uniform(-0.5, 3.5, rng.integers(0, 4)).tolist()) or None
    whole = summarize(t, w, om, p, changes)
    _same(summarize_chunks(_passes(t, w, om, p, size), changes), whole)


def test_chunked_settling_on_a_step_response_matches_its_closed_form():
    # omega_hat = 10 (1 - exp(-t / 0.5)) stays within 2 % of 10 from t = 0.5 ln 50
    t = np.arange(0, 10, 1e-3)
    w = 10 * (1 - np.exp(-t / 0.5))
    m = summarize_chunks(_passes(t, w, None, None, 977))
    final = np.mean(w[t >= t[-1] - 1.0])
    expected = -0.5 * np.log(1 - (1 - 0.02) * final / 10)
    assert m.settling_time_s == pytest.approx(expected, abs=1.1e-3)
    _same(m, summarize(t, w))


@pytest.mark.parametrize("spill", [False, True])
def test_columns_append_read_search_truncate(spill, tmp_path):
    rng = np.random.default_rng(3)
    ns = np.cumsum(rng.integers(0, 5, 10_000)).astype(np.int64)
    x = rng.normal(size=10_000)
    with Columns({"ns": np.int64, "x": np.float64}, tmp_path if spill else None) as c:
        assert c.spilled == spill
        for a in range(0, 10_000, 1234):
            c.append(ns=ns[a : a + 1234], x=x[a : a + 1234])
        assert len(c) == 10_000
        got = c.read(17, 9000)
        np.testing.assert_array_equal(got["ns"], ns[17:9000])
        np.testing.assert_array_equal(got["x"], x[17:9000])
        back = np.concatenate([ch["x"] for _, ch in c.chunks(size=999)])
        np.testing.assert_array_equal(back, x)
        q = rng.integers(-5, ns[-1] + 5, 500)
        for side in ("left", "right"):
            np.testing.assert_array_equal(c.search("ns", q, side), np.searchsorted(ns, q, side))
            np.testing.assert_array_equal(
                c.search("ns", q, side, 100, 5000), np.searchsorted(ns[100:5000], q, side)
            )
        c.truncate(5000)
        c.append(ns=ns[:10], x=x[:10])
        np.testing.assert_array_equal(c.read()["x"], np.concatenate((x[:5000], x[:10])))
        with pytest.raises(ValueError, match="all of"):
            c.append(ns=ns[:3])
    if spill:
        assert not list(tmp_path.iterdir())  # the spill folder is gone after close


def _runs_whole(ns, jump):
    return [0, *(np.flatnonzero(np.diff(ns) < -jump) + 1).tolist()]


@settings(max_examples=100, deadline=None)
@given(
    parts=st.lists(st.integers(1, 300), min_size=1, max_size=6),
    size=st.integers(1, 400),
    seed=st.integers(0, 2**31),
)
def test_truth_runs_equal_the_runs_of_the_whole_sequence(parts, size, seed):
    rng = np.random.default_rng(seed)
    jump = 500_000_000
    # runs restarting near 0, with small steps back inside (not ordered)
    ns = np.concatenate(
        [np.cumsum(rng.choice([1_000_000, 1_000_000, -2_000_000], p)) + 10**8 for p in parts]
    ).astype(np.int64)
    store = val.TruthStore(jump)
    for a in range(0, ns.shape[0], size):
        store.add(ns[a : a + size], np.zeros(min(size, ns.shape[0] - a)))
    starts = _runs_whole(ns, jump)
    assert [r.start for r in store.runs] == starts
    bounds = [*starts, ns.shape[0]]
    for r, a, b in zip(store.runs, bounds[:-1], bounds[1:]):
        assert (r.stop, r.ns_min, r.ns_max) == (b, ns[a:b].min(), ns[a:b].max())
        assert r.ordered == bool(np.all(np.diff(ns[a:b]) >= 0))
    store.close()


@pytest.mark.parametrize("spill", [False, True])
def test_truth_interpolation_equals_np_interp_over_the_run(spill, tmp_path, monkeypatch):
    monkeypatch.setattr(val, "TRUTH_WINDOW", 50)  # force the window splits
    rng = np.random.default_rng(5)
    tn = np.cumsum(rng.integers(1, 3_000_000, 5000)).astype(np.int64)
    tw = rng.normal(size=5000)
    store = val.TruthStore(10**9, tmp_path if spill else None)
    store.add(tn, tw)
    # samples in and beyond the span, out of order, some on truth stamps exactly
    x = np.concatenate((rng.integers(-(10**9), tn[-1] + 10**9, 3000), tn[::7])).astype(np.int64)
    rng.shuffle(x)
    t0 = int(tn[0]) - 12345
    got = store.interpolator(store.runs[0], t0)(x)
    want = np.interp((x - t0) / 1e9, (tn - t0) / 1e9, tw)
    np.testing.assert_array_equal(got, want)
    store.close()


@pytest.fixture(scope="module")
def record():
    """Two runs (a restart of the stamps), outliers, a gap and NaNs, with a 10x slower truth."""
    motor = MotorParams()
    parts, truth_ns, truth_w = [], [], []
    for omega, n in ((20.0, 9000), (14.0, 7000)):
        t = np.arange(n) / 2000.0
        i, v = aligned_signals(motor, omega, 2.0, t)
        ns = np.rint(t * 1e9).astype(np.int64) + 10**9
        ns[[1500, 4000]] += 7 * 10**9  # single outlier stamps
        i[2222] = np.nan
        keep = np.ones(n, bool)
        keep[6000:6100] = False  # a 50 ms gap
        parts.append((ns[keep], i[keep], v[keep]))
        truth_ns.append(ns[::10][ns[::10] < 10**9 + 4 * 10**9])
        truth_w.append(np.full(truth_ns[-1].shape, omega))
    return parts, truth_ns, truth_w


def _items(record, piece):
    """The record in pieces of ``piece`` samples, each run's truth spread in between."""
    parts, tn, tw = record
    for (ns, i, v), a, b in zip(parts, tn, tw):
        done = 0
        for k in range(0, ns.shape[0], piece):
            yield "samples", ns[k : k + piece], i[k : k + piece], v[k : k + piece]
            upto = a.shape[0] * min(k + piece, ns.shape[0]) // ns.shape[0]
            if upto > done:
                yield "truth", a[done:upto], b[done:upto]
                done = upto


def _run(record, piece, spill, monkeypatch, chunk=None):
    if chunk:
        monkeypatch.setattr(val, "CHUNK", chunk)
    v = val.validate_stream(
        _items(record, piece),
        MotorParams(),
        EstimatorParams(),
        ["paper", "frequency", "flux_pll"],
        [0.5, 2.0],
        variances=True,
        directory=spill,
    )
    rows = [{k: x for k, x in r.items() if k != "estimate_s"} for r in v.rows]
    arrays = v.arrays()
    v.close()
    return rows, arrays


def test_stream_equals_memory_whatever_the_input_pieces(record, tmp_path, monkeypatch):
    ref_rows, (t, est, om, var) = _run(record, 16000, None, monkeypatch)
    assert ref_rows[0]["resets"] == 1 and ref_rows[0]["runs"] == 2
    assert ref_rows[0]["stamps_outlier"] >= 4
    for piece, spill in ((1, None), (333, tmp_path), (5000, tmp_path)):
        rows, (t2, est2, om2, var2) = _run(record, piece, spill, monkeypatch)
        assert rows == ref_rows
        np.testing.assert_array_equal(t2, t)
        np.testing.assert_array_equal(om2, om)
        for m in est:
            np.testing.assert_array_equal(est2[m], est[m])
            np.testing.assert_array_equal(var2[m], var[m])


def test_truth_is_matched_run_by_run(record, monkeypatch):
    rows, (_, _, om, _) = _run(record, 4000, None, monkeypatch)
    parts = record[0]
    n0 = parts[0][0].shape[0]
    # run 1 compares with 20 rad/s, run 2 with 14: never the other run's truth (the
    # first two samples of run 2 are outliers of run 1 until the third confirms it)
    np.testing.assert_array_equal(om[: n0 + 2], 20.0)
    np.testing.assert_array_equal(om[n0 + 2 :], 14.0)
    # the metrics of the last run: truth 14, estimate converged on it
    assert rows[1]["omega_true_final"] == pytest.approx(14.0)
    assert rows[1]["omega_hat_final"] == pytest.approx(14.0, rel=1e-2)


def test_small_chunks_change_nothing_on_regular_stamps(record, monkeypatch):
    """The session's chunking (CHUNK) is no part of the result while stamps are regular."""
    parts = [(ns, i, v) for ns, i, v in record[0][:1]]
    ns, i, v = parts[0]
    keep = (ns < 10**9 + 3 * 10**9) & np.all(np.isfinite(i), axis=1)  # no outlier, no gap
    rec = ([(ns[keep][:5000], i[keep][:5000], v[keep][:5000])], record[1][:1], record[2][:1])
    ref, (_, est, _, _) = _run(rec, 5000, None, monkeypatch)
    rows, (_, est2, _, _) = _run(rec, 5000, None, monkeypatch, chunk=777)
    for r1, r2 in zip(ref, rows):
        for k in r1:
            if isinstance(r1[k], float):
                assert r2[k] == pytest.approx(r1[k], rel=1e-12, abs=1e-12), k
            elif not isinstance(r1[k], list):
                assert r2[k] == r1[k], k
    for m in est:
        np.testing.assert_allclose(est2[m], est[m], rtol=1e-12, atol=1e-12)


def test_decimated_plot_keeps_every_series_extremes(record, tmp_path, monkeypatch):
    import sensorless_speed.plots as plots

    seen = {}

    def fake(path, t, estimates, omega=None, title="", max_points=20000):
        seen.update(t=t, est=estimates, omega=omega)
        return path

    monkeypatch.setattr(plots, "plot_estimates", fake)
    v = val.validate_stream(
        _items(record, 4000), MotorParams(), EstimatorParams(), ["paper", "frequency"]
    )
    t, est, om, _ = v.arrays()
    v.plot(tmp_path / "p.png", points=600)
    v.close()
    assert seen["t"].shape[0] <= 600 and np.isin(seen["t"], t).all()
    for m in est:
        assert seen["est"][m].max() == est[m].max() and seen["est"][m].min() == est[m].min()
        e, e_dec = om - est[m], seen["omega"] - seen["est"][m]
        assert e_dec.max() == e.max() and e_dec.min() == e.min()


def test_tail_noise_equals_the_standard_deviation_of_the_last_seconds(record, monkeypatch):
    monkeypatch.setattr(val, "CHUNK", 1000)  # several chunks in the tail
    v = val.validate_stream(
        _items(record, 4000), MotorParams(), EstimatorParams(), ["frequency", "flux_pll"]
    )
    t, est, om, _ = v.arrays()
    for m in est:
        tail = t >= t[-1] - 2.0
        assert v.tail_noise(m) == pytest.approx(np.std((om - est[m])[tail]), rel=1e-12)
    v.close()
