"""The estimator node's message handlers under arbitrary messages (hypothesis)."""

from __future__ import annotations

import math

from geometry_msgs.msg import Vector3Stamped
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sensorless_speed_ros.nodes.speed_estimator import SpeedEstimatorNode
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)


@st.composite
def arrays(draw):
    msg = Float64MultiArray()
    dims = draw(st.lists(st.tuples(st.integers(0, 12), st.integers(0, 70)), max_size=3))
    msg.layout.dim = [MultiArrayDimension(label="d", size=a, stride=b) for a, b in dims]
    msg.layout.data_offset = draw(st.integers(0, 5))
    msg.data = draw(st.lists(FLOATS, max_size=70))
    if draw(st.booleans()):  # often a well-formed layout with wild values
        n = draw(st.integers(0, 10))
        msg.layout.dim = [
            MultiArrayDimension(label="sample", size=n, stride=5 * n),
            MultiArrayDimension(label="channel", size=5, stride=5),
        ]
        msg.layout.data_offset = 0
        msg.data = draw(st.lists(FLOATS, min_size=5 * n, max_size=5 * n))
    return msg


@st.composite
def vectors(draw):
    m = Vector3Stamped()
    m.header.stamp.sec = draw(st.integers(-(2**31), 2**31 - 1))
    m.header.stamp.nanosec = draw(st.integers(0, 999_999_999))
    m.vector.x, m.vector.y = draw(FLOATS), draw(FLOATS)
    return m


def test_handlers_take_anything(ros_single):
    node = ros_single.add(SpeedEstimatorNode(context=ros_single.context))
    published = []
    node.pub_speed.publish = lambda m: published.append(m.twist.twist.angular.z)

    @settings(
        max_examples=300,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    )
    @given(
        st.lists(
            st.one_of(
                arrays().map(lambda m: ("b", m)),
                vectors().map(lambda m: ("i", m)),
                vectors().map(lambda m: ("v", m)),
            ),
            max_size=20,
        )
    )
    def run(msgs):
        for kind, m in msgs:
            {"b": node._on_batch, "i": node._on_current, "v": node._on_voltage}[kind](m)
        node._flush()
        node._diagnostics()
        s = node.session
        assert s.samples_in == s.samples_used + s.samples_rejected
        assert all(math.isfinite(w) for w in published)

    run()
    assert node.session.samples_in > 0 and node.session.batches_malformed > 0
