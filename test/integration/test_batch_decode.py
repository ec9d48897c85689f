"""Batches decoded as views on the CDR buffer equal rosbags' own decoding (issue 13).

The expectation comes from rosbags' CDR deserializer (an independent
implementation of the same format) followed by the live node's layout checks;
messages are built with rclpy's serializer, with labels of every length (all
alignments), data offsets, wrong layouts and cuts.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from sensorless_speed_ros import bag as bg
from sensorless_speed_ros import convert as cv


def _msg(n, c, labels, offset, extra, strides=None, values=None):
    m = Float64MultiArray()
    s0, s1 = strides or (n * c, c)
    m.layout.dim = [
        MultiArrayDimension(label=labels[0], size=n, stride=s0),
        MultiArrayDimension(label=labels[1], size=c, stride=s1),
    ]
    m.layout.data_offset = offset
    count = offset + n * c + extra
    data = np.arange(count, dtype=float) * 0.5 - 3.0 if values is None else values
    m.data = data.tolist()
    return serialize_message(m)


def _reference(raw):
    """rosbags' deserializer, then the live node's layout checks."""
    # (rclpy pads some messages at the end, which rosbags alone refuses)
    msg = bg._deserialize_lenient(raw, "std_msgs/msg/Float64MultiArray")

    class Adapter:  # rosbags' message shaped as parse_table expects
        layout = msg.layout
        data = np.asarray(msg.data, dtype=np.float64)

    return cv.parse_table(Adapter, 5)


label = st.text(alphabet="abcdefgh", min_size=0, max_size=11)


@settings(max_examples=300, deadline=None)
@given(
    n=st.integers(0, 40),
    labels=st.tuples(label, label),
    offset=st.integers(0, 7),
    extra=st.integers(0, 3),
)
def test_view_equals_rosbags_decoding(n, labels, offset, extra):
    raw = _msg(n, 5, labels, offset, extra)
    got = bg.batch_rows(raw)
    np.testing.assert_array_equal(got, _reference(raw))
    assert got.base is not None  # a view, not a copy


@settings(max_examples=200, deadline=None)
@given(
    n=st.integers(1, 20),
    c=st.integers(1, 7),
    labels=st.tuples(label, label),
    strides=st.one_of(st.none(), st.tuples(st.integers(0, 200), st.integers(0, 9))),
    short=st.integers(0, 3),
)
def test_bad_layouts_are_malformed_exactly_when_the_live_checks_say_so(
    n, c, labels, strides, short
):
    count = max(n * c - short, 0)
    raw = _msg(n, c, labels, 0, 0, strides, values=np.ones(count))
    try:
        _reference(raw)
        live_ok = True
    except cv.MalformedMessage:
        live_ok = False
    try:
        bg.batch_rows(raw)
        ok = True
    except cv.MalformedMessage:
        ok = False
    assert ok == live_ok


def test_a_cut_message_is_malformed_never_an_exception():
    raw = _msg(30, 5, ("sample", "channel"), 0, 0)
    for cut in range(len(raw)):
        try:
            rows = bg.batch_rows(raw[:cut])
        except cv.MalformedMessage:
            continue
        pytest.fail(f"a message cut at {cut} of {len(raw)} bytes decoded to {rows.shape}")
    big_endian = b"\x00\x00" + raw[2:]
    with pytest.raises(cv.MalformedMessage):
        bg.batch_rows(big_endian)


def test_stamps_of_batches_equal_the_per_row_conversion():
    rng = np.random.default_rng(5)
    tables = []
    for k in range(50):
        t = np.round((k * 100 + np.arange(100)) * 5e-5, 9)
        if k == 7:
            t[3], t[9] = np.nan, 1e12  # not stamps: 0 and rejected downstream
        tables.append(np.column_stack((t, rng.standard_normal((100, 4)))))
    ns, i_ab, v_ab = bg._fill_columns(tables)
    rows = np.vstack(tables)
    np.testing.assert_array_equal(ns, cv.rows_to_ns(rows[:, 0])[0])
    np.testing.assert_array_equal(i_ab, rows[:, 1:3])
    np.testing.assert_array_equal(v_ab, rows[:, 3:5])
    assert ns[703] == 0 and ns[709] == 0 and ns[704] == round(rows[704, 0] * 1e9)


@settings(max_examples=300, deadline=None)
@given(
    t=st.lists(
        st.one_of(
            st.floats(allow_nan=True, allow_infinity=True),
            st.floats(-4.1e9, 4.1e9),
            st.integers(-(10**18), 10**18).map(lambda k: k / 1e9),  # stamps written as ns / 1e9
        ),
        max_size=2 * cv.SMALL_BATCH,
    )
)
def test_small_batches_convert_stamps_as_the_array_path(t):
    """The plain-float path of a small batch equals the numpy path, bad times included."""
    t = np.array(t, dtype=np.float64)
    ns, bad = cv.rows_to_ns(t)
    # the numpy path: the same times behind enough padding to leave the small path
    pad = np.zeros(cv.SMALL_BATCH + 1)
    ns_a, bad_a = cv.rows_to_ns(np.concatenate((t, pad)))
    np.testing.assert_array_equal(ns, ns_a[: t.shape[0]])
    np.testing.assert_array_equal(bad, bad_a[: t.shape[0]])
    assert ns.dtype == np.int64 and bad.dtype == bool
    # and the rule itself: ns = round(t x 1e9), bad (stamp 0) beyond 4e9 s or not finite
    for x, k, b in zip(t.tolist(), ns.tolist(), bad.tolist()):
        ok = math.isfinite(x) and abs(x) <= 4e9
        assert b == (not ok) and k == (round(x * 1e9) if ok else 0)


@settings(max_examples=300, deadline=None)
@given(
    frame=st.text(alphabet="abcxyz_", max_size=9),
    names=st.lists(st.text(alphabet="rotwhel", min_size=1, max_size=7), min_size=1, max_size=3),
    n_pos=st.integers(0, 3),
    n_eff=st.integers(0, 3),
    velocity=st.floats(allow_nan=True, allow_infinity=True, width=64),
    sec=st.integers(-(2**31), 2**31 - 1),
    nsec=st.integers(0, 999_999_999),
)
def test_truth_view_equals_deserializing_each_message(
    frame, names, n_pos, n_eff, velocity, sec, nsec
):
    from sensor_msgs.msg import JointState

    names = list(dict.fromkeys(names))
    raws = []
    for k in range(3):  # same layout, other values: the view path
        m = JointState()
        m.header.frame_id = frame
        m.header.stamp.sec, m.header.stamp.nanosec = sec, (nsec + k) % 1_000_000_000
        m.name = names
        m.position = [0.5 * k] * n_pos
        m.velocity = [velocity + k if j == len(names) - 1 else -1.0 for j in range(len(names))]
        m.effort = [2.0] * n_eff
        raws.append(serialize_message(m))
    joint = names[-1] if len(names) > 1 else None
    ns, w = bg.truth_arrays(raws, joint, Path("x"))
    want_ns, want_w = [], []
    for raw in raws:  # independent: rosbags' deserializer, one message at a time
        msg = bg._deserialize_lenient(raw, "sensor_msgs/msg/JointState")
        v = float(msg.velocity[len(names) - 1])
        if np.isfinite(v):
            want_ns.append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
            want_w.append(v)
    assert ns.tolist() == want_ns
    np.testing.assert_array_equal(w, np.array(want_w))
