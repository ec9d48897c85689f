"""A drive that publishes phase currents and no voltage: the frequency methods run on the
current alone, in-process and as separate processes; the others say what they miss."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from helpers import RosContext
from rclpy.parameter import Parameter
from sensorless_speed.estimators import estimate
from sensorless_speed.frames import inverse_clarke
from sensorless_speed.params import EstimatorParams, MotorParams
from sensorless_speed_ros.nodes.common import data_qos
from sensorless_speed_ros.nodes.speed_estimator import SpeedEstimatorNode
from test_nodes_inprocess import Probe

from sensorless_speed_ros import convert as cv

HERE = Path(__file__).resolve().parent
N = 2000


def _phase_currents():
    t = np.arange(N) * 1e-3
    i_ab = 5.0 * np.column_stack((np.cos(60 * t), np.sin(60 * t)))
    return t, i_ab


def _run(ctx, method):
    import rclpy

    est = ctx.add(
        SpeedEstimatorNode(
            context=ctx.context,
            parameter_overrides=[
                Parameter("estimator.method", value=method),
                Parameter("diagnostics_period", value=0.2),
            ],
        )
    )
    pub_node = ctx.add(rclpy.create_node("drive", context=ctx.context))
    pub = pub_node.create_publisher(Vector3Stamped, cv.TOPIC_CURRENT, data_qos(1000))
    probe = Probe(ctx)
    assert ctx.spin_until(lambda: pub.get_subscription_count() > 0, 10.0)
    t, i_ab = _phase_currents()
    for k in range(N):
        a, b, c = inverse_clarke(i_ab[k, 0], i_ab[k, 1], 0.05)
        m = cv.vector3_stamped(10**12 + k * 1_000_000, a, b, "stator_abc")
        m.vector.z = float(c)
        pub.publish(m)
        if k % 50 == 0:
            ctx.spin_until(lambda: False, 0.001)
    return est, probe, t, i_ab


def test_frequency_runs_on_phase_currents_alone(ros_single):
    est, probe, t, i_ab = _run(ros_single, "frequency")
    ctx = ros_single
    assert ctx.spin_until(lambda: est.session.samples_in == N, 10.0), est.session.samples_in
    assert ctx.spin_until(lambda: probe.diag and probe.diag[-1][2]["samples_in"] == str(N), 5.0)
    values = probe.diag[-1][2]
    assert values["inputs"] == "current"
    assert values["samples_unpaired"] == "0" and values["samples_pending"] == "0"
    assert float(values["zero_sequence_current"]) == pytest.approx(0.05, rel=1e-9)
    # the same as the core on the Clarke-transformed current with no voltage
    r = estimate(t, i_ab, np.zeros_like(i_ab), MotorParams(), EstimatorParams(method="frequency"))
    assert est.session.estimator.omega_hat == pytest.approx(r.omega_hat[-1], abs=1e-9)
    assert probe.speed[-1][1] == pytest.approx(20.0, rel=1e-6)


def test_paper_says_it_waits_for_the_voltage(ros_single):
    _, probe, _, _ = _run(ros_single, "paper")
    ctx = ros_single
    assert ctx.spin_until(
        lambda: probe.diag and "waiting for motor/voltage_ab" in probe.diag[-1][1], 10.0
    ), probe.diag[-1:]
    assert probe.diag[-1][0] >= 1 and not probe.speed
    assert "needs the voltage" in probe.diag[-1][1]


def test_current_only_as_separate_processes(procs, domain):
    est = procs.start(
        "sensorless_speed_ros.nodes.speed_estimator",
        ["-p", "estimator.method:=frequency_rls", "-p", "diagnostics_period:=0.25"],
    )
    ctx = RosContext(domain)
    try:
        probe = Probe(ctx)
        pub = procs.run([sys.executable, str(HERE / "current_pub.py"), "3.0"], "current_pub")
        assert ctx.spin_until(lambda: not pub.alive(), 60.0), pub.output()
        assert pub.wait(1) == 0 and "sent 3000" in pub.output()
        assert ctx.spin_until(
            lambda: probe.diag and probe.diag[-1][2]["samples_in"] == "3000", 15.0
        ), probe.diag[-1:]
    finally:
        ctx.close()
    values = probe.diag[-1][2]
    assert values["inputs"] == "current" and values["samples_unpaired"] == "0"
    assert math.isclose(float(values["zero_sequence_current"]), 0.05, rel_tol=1e-9)
    assert probe.speed[-1][1] == pytest.approx(20.0, rel=1e-6)
    assert est.stop() == 0


def test_a_silent_voltage_publisher_times_out_and_a_returning_voltage_pairs_again(ros_single):
    """A voltage publisher that is matched but never publishes: after voltage_timeout of
    currents the frequency method runs on the current alone (the currents that waited
    included, so the estimate equals the core's on the whole current), the diagnostics
    say why; a voltage that then arrives is paired again and counted."""
    import rclpy

    ctx = ros_single
    est = ctx.add(
        SpeedEstimatorNode(
            context=ctx.context,
            parameter_overrides=[
                Parameter("estimator.method", value="frequency"),
                Parameter("diagnostics_period", value=0.2),
                Parameter("voltage_timeout", value=0.3),
            ],
        )
    )
    drive = ctx.add(rclpy.create_node("drive", context=ctx.context))
    pub_i = drive.create_publisher(Vector3Stamped, cv.TOPIC_CURRENT, data_qos(1000))
    pub_v = drive.create_publisher(Vector3Stamped, cv.TOPIC_VOLTAGE, data_qos(1000))
    probe = Probe(ctx)
    assert ctx.spin_until(
        lambda: pub_i.get_subscription_count() > 0 and est._voltage_publishers > 0, 10.0
    )
    import time

    t, i_ab = _phase_currents()
    k = 0
    started = time.monotonic()
    # currents only, slowly enough that the timeout passes while they arrive
    while not est._voltage_silent and k < N // 2:
        pub_i.publish(cv.vector3_stamped(10**12 + k * 1_000_000, *i_ab[k]))
        k += 1
        if k % 20 == 0:
            ctx.spin_until(lambda: False, 0.02)
    assert est._voltage_silent, "the silent voltage never timed out"
    waited = time.monotonic() - started
    for j in range(k, k + 200):  # more currents on their own
        pub_i.publish(cv.vector3_stamped(10**12 + j * 1_000_000, *i_ab[j]))
    k += 200
    assert ctx.spin_until(lambda: est.session.samples_in == k, 10.0), (est.session.samples_in, k)
    assert ctx.spin_until(lambda: probe.diag and probe.diag[-1][2]["samples_in"] == str(k), 5.0), (
        probe.diag[-1:]
    )
    level, text, values = probe.diag[-1]
    assert values["inputs"] == "current" and level == 1
    assert "silent" in text and "runs on the current alone" in text, text
    assert values["voltage_timeouts"] == "1" and values["samples_unpaired"] == "0"
    r = estimate(
        t[:k], i_ab[:k], np.zeros((k, 2)), MotorParams(), EstimatorParams(method="frequency")
    )
    assert est.session.estimator.omega_hat == pytest.approx(r.omega_hat[-1], abs=1e-9)
    assert waited >= 0.3  # not before voltage_timeout of currents
    # the voltage comes back: pairs again, counted
    v_ab = 0.5 * i_ab
    for j in range(k, k + 100):
        stamp = 10**12 + j * 1_000_000
        pub_i.publish(cv.vector3_stamped(stamp, *i_ab[j]))
        pub_v.publish(cv.vector3_stamped(stamp, *v_ab[j]))
    k += 100
    assert ctx.spin_until(lambda: est.voltage_returns == 1 and est.session.samples_in >= k, 10.0)
    assert ctx.spin_until(
        lambda: probe.diag and probe.diag[-1][2]["inputs"] == "current+voltage", 5.0
    ), probe.diag[-1:]
    assert probe.diag[-1][2]["voltage_returns"] == "1"
