"""Streaming a bag: the bounded pairer against the whole-record pairing, a bag read in
many small chunks against one chunk, and speed_validate's output the same either way."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import serialize_message
from sensorless_speed.params import DriveParams, MotorParams
from sensorless_speed.scenarios import constant
from sensorless_speed.simulate import simulate
from sensorless_speed_ros.cli import speed_validate

from sensorless_speed_ros import bag as bg
from sensorless_speed_ros import convert as cv


def _streams(seed, n, runs, drop, swap):
    """Current and voltage stamps: ``runs`` runs of the same stamps, some dropped,
    neighbours swapped (a voltage may come before its current)."""
    rng = np.random.default_rng(seed)
    base = np.arange(n, dtype=np.int64) * 1000
    i_ns = np.concatenate([base] * runs)
    v_ns = i_ns.copy()
    i_ns = i_ns[rng.random(i_ns.shape[0]) >= drop]
    v_ns = v_ns[rng.random(v_ns.shape[0]) >= drop]
    for arr in (i_ns, v_ns):
        if arr.shape[0] < 2:
            continue
        k = np.flatnonzero(rng.random(arr.shape[0] - 1) < swap)
        arr[k], arr[k + 1] = arr[k + 1].copy(), arr[k].copy()
    return i_ns, v_ns


def _push_all(i_ns, v_ns, size_i, size_v, window):
    p = bg.WindowPairer(window)
    i_xy = np.column_stack((np.arange(i_ns.shape[0]), i_ns)).astype(float)
    v_xy = np.column_stack((-np.arange(v_ns.shape[0]), v_ns)).astype(float)
    out, a, b = [], 0, 0
    while a < i_ns.shape[0] or b < v_ns.shape[0]:
        ns, i, v = p.push(
            i_ns[a : a + size_i], i_xy[a : a + size_i], v_ns[b : b + size_v], v_xy[b : b + size_v]
        )
        out.append((ns, i, v))
        a, b = a + size_i, b + size_v
        assert p._i[0].shape[0] + p._v[0].shape[0] <= 2 * window + size_i + size_v
    out.append(p.finish())
    ns, i, v = (np.concatenate(x) for x in zip(*out))
    return ns, i, v, p


@settings(max_examples=120, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    n=st.integers(1, 400),
    runs=st.integers(1, 3),
    drop=st.sampled_from([0.0, 0.05, 0.3]),
    swap=st.sampled_from([0.0, 0.1]),
    size_i=st.integers(1, 300),
    size_v=st.integers(1, 300),
)
def test_window_pairer_equals_whole_record_pairing(seed, n, runs, drop, swap, size_i, size_v):
    i_ns, v_ns = _streams(seed, n, runs, drop, swap)
    ns, i, v, p = _push_all(i_ns, v_ns, size_i, size_v, window=10**9)
    ii, vi = bg.pair_in_order(i_ns, v_ns)
    np.testing.assert_array_equal(ns, i_ns[ii])
    np.testing.assert_array_equal(i[:, 0], ii)  # the same currents, in their order
    np.testing.assert_array_equal(-v[:, 0], vi)  # with the same voltages
    assert (
        p.unpaired(i_ns.shape[0], v_ns.shape[0]) == i_ns.shape[0] + v_ns.shape[0] - 2 * ii.shape[0]
    )


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31), window=st.integers(1, 200), size=st.integers(1, 100))
def test_a_small_window_bounds_memory_and_keeps_exact_pairs_in_order(seed, window, size):
    i_ns, v_ns = _streams(seed, 500, 2, 0.2, 0.1)
    ns, i, v, _ = _push_all(i_ns, v_ns, size, size, window)  # asserts the bound on the way
    np.testing.assert_array_equal(i[:, 1], ns)  # exact stamps
    np.testing.assert_array_equal(v[:, 1], ns)
    assert np.all(np.diff(i[:, 0]) > 0)  # in the current's order, each current once
    assert np.unique(v[:, 0]).shape[0] == v.shape[0]


@pytest.fixture(scope="module")
def hostile_bag(tmp_path_factory):
    """Pairs over a restart of the stamps, lost voltages, outlier stamps and a gap; truth."""
    path = tmp_path_factory.mktemp("stream") / "bag"
    runs = [
        simulate(constant(xi0=x, duration=4.0), MotorParams(), DriveParams(A0=x), 500.0)
        for x in (60.0, 45.0)
    ]
    w = bg.open_writer(path)
    ci = bg.add_topic(w, cv.TOPIC_CURRENT, bg.SUITE_TOPICS[cv.TOPIC_CURRENT])
    cvv = bg.add_topic(w, cv.TOPIC_VOLTAGE, bg.SUITE_TOPICS[cv.TOPIC_VOLTAGE])
    ct = bg.add_topic(w, cv.TOPIC_TRUTH, bg.SUITE_TOPICS[cv.TOPIC_TRUTH])
    log = 10**9
    for r, s in enumerate(runs):
        for k, stamp in enumerate(cv.sec_to_ns(t) for t in s.t.tolist()):
            log += 1000
            st_ = stamp + (5 * 10**9 if k in (300, 1100) else 0)
            if r == 0 and 1500 <= k < 1520:
                continue
            w.write(ci, log, serialize_message(cv.vector3_stamped(st_, *s.i_ab[k])))
            if k % 97 != 5:
                w.write(cvv, log + 1, serialize_message(cv.vector3_stamped(st_, *s.v_ab[k])))
            if k % 10 == 0:
                msg = cv.joint_state_msg(stamp, s.theta[k], s.omega[k], s.tau_e[k])
                w.write(ct, log + 2, serialize_message(msg))
    w.close()
    return path


def test_a_bag_read_in_small_chunks_equals_one_chunk(hostile_bag, monkeypatch):
    whole = bg.read_samples(hostile_bag)  # every message in one decoding step
    assert whole.messages < bg.CHUNK_MESSAGES and whole.unpaired > 0
    monkeypatch.setattr(bg.reader, "CHUNK_MESSAGES", 37)
    small = bg.read_samples(hostile_bag)
    for k in ("ns", "i_ab", "v_ab", "truth_ns", "truth_omega"):
        np.testing.assert_array_equal(getattr(small, k), getattr(whole, k))
    assert (small.unpaired, small.messages) == (whole.unpaired, whole.messages)
    # and the pairs are the whole-record pairing of the decoded streams
    ii, _ = bg.pair_in_order(*(bg.vector_rows(r)[0] for r in _raws(hostile_bag)))
    assert ii.shape[0] == whole.ns.shape[0]


def _raws(path):
    out = {cv.TOPIC_CURRENT: [], cv.TOPIC_VOLTAGE: []}
    src = bg.open_bag(path)
    for c, _t, raw in src.messages():
        key = c.topic.lstrip("/")
        if key in out:
            out[key].append(raw)
    src.close()
    return out[cv.TOPIC_CURRENT], out[cv.TOPIC_VOLTAGE]


def test_speed_validate_output_does_not_depend_on_chunks(
    hostile_bag, tmp_path, monkeypatch, capsys
):
    def run(tag):
        args = [str(hostile_bag), "--method", "all", "--csv", str(tmp_path / f"{tag}.csv")]
        args += ["--json", str(tmp_path / f"{tag}.json")]
        assert speed_validate.main(args) == 0
        return capsys.readouterr().out

    table = run("one")
    monkeypatch.setattr(bg.reader, "CHUNK_MESSAGES", 50)
    assert run("small") == table
    assert (tmp_path / "one.csv").read_bytes() == (tmp_path / "small.csv").read_bytes()
    assert (tmp_path / "one.json").read_text() == (tmp_path / "small.json").read_text()
    assert "| paper |" in table


def test_a_batch_bag_with_empty_pair_topics_is_streamed(tmp_path, monkeypatch, capsys):
    """The recorder makes every topic it subscribed to: empty pair topics beside the
    batches must not make the bag "pairs+batches" (which is read whole)."""
    path = tmp_path / "bag"
    s = simulate(constant(xi0=60.0, duration=2.0), MotorParams(), DriveParams(A0=60.0), 1000.0)
    w = bg.open_writer(path)
    for topic in (cv.TOPIC_CURRENT, cv.TOPIC_VOLTAGE):
        bg.add_topic(w, topic, bg.SUITE_TOPICS[topic])
    cb = bg.add_topic(w, cv.TOPIC_SAMPLES, bg.SUITE_TOPICS[cv.TOPIC_SAMPLES])
    for a in range(0, len(s.t), 100):
        sl = slice(a, a + 100)
        msg = cv.samples_msg(s.t[sl], s.i_ab[sl], s.v_ab[sl])
        w.write(cb, cv.sec_to_ns(s.t[a]), serialize_message(msg))
    w.close()
    stream = bg.stream_samples(path)
    assert stream.label == "batches" and not stream.current_only
    stream.close()

    def whole(*a, **k):
        raise AssertionError("read whole")

    from sensorless_speed_ros.cli import bag_validation

    monkeypatch.setattr(bag_validation, "read_samples", whole)  # where the per-bag run reads
    assert speed_validate.main([str(path), "--method", "frequency"]) == 0
    assert f"{len(s.t)} samples (batches)" in capsys.readouterr().err
