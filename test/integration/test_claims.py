"""Behaviours the README claims that had no test: estimator/regression, /clock, time_origin
now, bag_player start_offset and topics, bag_recorder compress and stop_after_idle, and
the demo's live == offline."""

from __future__ import annotations

import re
import sys
import time

import numpy as np
import pytest
from helpers import ROOT, RosContext, new_domain_id, params
from rclpy.parameter import Parameter
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock
from sensorless_speed.estimators import estimate
from sensorless_speed.params import EstimatorParams, MotorParams
from sensorless_speed_ros.nodes.common import data_qos
from sensorless_speed_ros.nodes.motor_sim import MotorSimNode
from sensorless_speed_ros.nodes.speed_estimator import SpeedEstimatorNode
from std_msgs.msg import Float64MultiArray

from sensorless_speed_ros import convert as cv


def test_regression_topic_clock_and_wall_clock_stamps(ros_single):
    ctx = ros_single
    import rclpy

    probe = ctx.add(rclpy.create_node("probe", context=ctx.context))
    samples, regression, clocks = [], [], []
    qos = data_qos(1000)
    probe.create_subscription(
        Float64MultiArray, cv.TOPIC_SAMPLES, lambda m: samples.append(cv.parse_samples(m)), qos
    )
    probe.create_subscription(
        Float64MultiArray,
        cv.TOPIC_REGRESSION,
        lambda m: regression.append(cv.parse_table(m, 5)),
        qos,
    )
    probe.create_subscription(Clock, "/clock", lambda m: clocks.append(cv.stamp_ns(m.clock)), 100)
    est = ctx.add(
        SpeedEstimatorNode(
            context=ctx.context,
            parameter_overrides=[
                Parameter("publish_regression", value=True),
                Parameter("estimator.method", value="frequency"),
            ],
        )
    )
    wall = time.time()
    sim = ctx.add(
        MotorSimNode(
            context=ctx.context,
            parameter_overrides=[
                Parameter(k, value=v)
                for k, v in {
                    "scenario.name": "constant",
                    "scenario.duration": 2.0,
                    "batch_size": 50,
                    "real_time_factor": 0.0,
                    "publish_clock": True,
                    "time_origin": "now",
                    "wait_for_subscribers": 2,
                }.items()
            ],
        )
    )
    assert ctx.spin_until(lambda: sim.done, 60.0)
    assert ctx.spin_until(lambda: sum(len(r) for r in regression) >= 2001, 20.0)
    # the probe's own subscriptions may lag the estimator's (which takes its queue in
    # one go): wait for every batch, and for the /clock of the last one
    assert ctx.spin_until(lambda: sum(len(b) for b in samples) >= 2001, 20.0)
    last_ns = cv.rows_to_ns(np.vstack(samples)[-1:, 0])[0][0]
    ctx.spin_until(lambda: clocks and abs(clocks[-1] - last_ns) < 1000, 10.0)
    s = np.vstack(samples)
    reg = np.vstack(regression)
    # time_origin now: stamps from the wall clock at start, whole milliseconds
    assert abs(s[0, 0] - wall) < 30.0 and s[0, 0] > 1.7e9
    assert np.allclose(np.diff(s[:, 0]), 1e-3, atol=1e-6)
    # /clock follows the samples: its newest is the last sample's stamp
    ns, _ = cv.rows_to_ns(s[:, 0])  # as the estimator reads the batch's float seconds
    # (float seconds of a wall-clock stamp resolve 0.24 us: the batch layout's limit)
    assert clocks and abs(clocks[-1] - ns[-1]) < 1000
    # estimator/regression rows (t, psi, phi, omega_hat, error) are the core's on the same samples
    np.testing.assert_allclose(reg[:, 0], s[:, 0], rtol=0, atol=1e-6)
    t = (ns - ns[0] // 10**9 * 10**9) / 1e9
    r = estimate(t, s[:, 1:3], s[:, 3:5], MotorParams(), EstimatorParams(method="frequency"))
    np.testing.assert_allclose(reg[:, 3], r.omega_hat, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(reg[:, 1], r.psi, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(reg[:, 2], r.phi)
    assert est.session.samples_in == 2001


def test_player_start_offset_and_topics(recorded_bag, procs, domain):
    ctx = RosContext(domain)
    try:
        import rclpy
        from sensor_msgs.msg import JointState

        node = ctx.add(rclpy.create_node("probe", context=ctx.context))
        batches, truth = [], []
        node.create_subscription(
            Float64MultiArray,
            cv.TOPIC_SAMPLES,
            lambda m: batches.append(cv.parse_samples(m)),
            data_qos(1000),
        )
        node.create_subscription(
            JointState, cv.TOPIC_TRUTH, lambda m: truth.append(m), data_qos(1000)
        )
        player = procs.start(
            "sensorless_speed_ros.nodes.bag_player",
            params(
                {
                    "bag": recorded_bag,
                    "rate": "0.0",
                    "start_offset": "1.0",
                    "topics": "[motor/samples_ab]",
                }
            ),
        )
        assert ctx.spin_until(lambda: not player.alive(), 60.0), player.output()
        assert player.wait(1) == 0, player.output()
        ctx.spin_until(lambda: sum(len(b) for b in batches) >= 2001, 5.0)
    finally:
        ctx.close()
    rows = np.vstack(batches)
    # the recording's batches start at 0, 0.05, ...: from 1 s on, only samples_ab
    assert rows[0, 0] == pytest.approx(1.0) and rows[-1, 0] == pytest.approx(3.0)
    assert rows.shape[0] == 2001 and not truth


def test_recorder_compress_and_stop_after_idle(procs, tmp_path):
    bag = tmp_path / "z"
    rec = procs.start(
        "sensorless_speed_ros.nodes.bag_recorder",
        params(
            {
                "output": bag,
                "compress": "true",
                "stop_after_idle": "5.0",
                "topics": "[motor/samples_ab]",
            }
        ),
    )
    sim = procs.start(
        "sensorless_speed_ros.nodes.motor_sim",
        params(
            {
                "scenario.duration": "1.0",
                "batch_size": "100",
                "real_time_factor": "0.0",
                "wait_for_subscribers": "1",
            }
        ),
    )
    assert sim.wait(60) == 0, sim.output()
    # nothing stops the recorder but its own idle timer (5 s: longer than the
    # simulator's start-up handshake, which waits for the first acknowledgement)
    assert rec.wait(30) == 0, rec.output()
    assert "bag closed: 11 messages" in rec.output()
    with Reader(bag) as r:
        assert r.topics["/motor/samples_ab"].msgcount == 11
    f = next(bag.glob("*.mcap")).read_bytes()
    # zstd frames (magic 28 b5 2f fd) inside the chunks, and far fewer bytes than raw
    assert b"\x28\xb5\x2f\xfd" in f and b"zstd" in f
    assert len(f) < 11 * 100 * 5 * 8


def test_demo_live_equals_offline(tmp_path):
    import subprocess

    domain = new_domain_id()
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "sensorless_speed_ros.cli.sensorless_demo",
            "--duration",
            "3",
            "--rtf",
            "10",
            "--out",
            str(tmp_path / "demo"),
            "--domain-id",
            str(domain),
        ],
        capture_output=True,
        text=True,
        timeout=240,
        cwd=ROOT,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    m = re.search(r"difference (\S+)\)", out.stdout)
    assert m, out.stdout
    assert abs(float(m.group(1))) <= 1e-9
