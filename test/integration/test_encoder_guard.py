"""encoder_guard live, in one process with motor_sim (its encoder breaks) and
speed_estimator (flux_pll, the salient motor's true model): the switch to the estimate
when the encoder sticks, no step in the published position, the speed right after it;
and bad messages counted, never a traceback."""

from __future__ import annotations

import math

import numpy as np
from helpers import ROOT
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from sensorless_speed.config import flatten, load_params_file
from sensorless_speed_ros.nodes.common import data_qos
from sensorless_speed_ros.nodes.encoder_guard import EncoderGuardNode
from sensorless_speed_ros.nodes.motor_sim import MotorSimNode
from sensorless_speed_ros.nodes.speed_estimator import SpeedEstimatorNode

CONFIG = ROOT / "config" / "foc_idle_load_step_ipm.yaml"
FAULT_AT = 1.5  # s: after the load step, at 78.5 rad/s (235 rad/s electrical)


def _params(node: str, extra: dict) -> list[Parameter]:
    tree = flatten(load_params_file(CONFIG, node))
    tree.update(extra)
    return [Parameter(k, value=v) for k, v in tree.items()]


def test_a_stuck_encoder_is_replaced_by_the_estimate_without_a_step(ros_single):
    import rclpy

    ctx = ros_single
    states, truth = [], []
    probe = ctx.add(rclpy.create_node("probe", context=ctx.context))
    probe.create_subscription(
        JointState,
        "joint_states",
        lambda m: states.append(
            (m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.position[0], m.velocity[0])
        ),
        data_qos(100000),
    )
    probe.create_subscription(
        JointState,
        "motor/joint_state",
        lambda m: truth.append(
            (m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.position[0], m.velocity[0])
        ),
        data_qos(100000),
    )
    # the dropout timeout is on the node's clock, and one process runs all four nodes on a
    # loaded machine (CI: a stall of 0.5 s seen at start-up): not what this test is about
    guard = ctx.add(
        EncoderGuardNode(
            context=ctx.context,
            parameter_overrides=[Parameter("n_p", value=3), Parameter("timeout", value=5.0)],
        )
    )
    ctx.add(
        SpeedEstimatorNode(
            context=ctx.context,
            # one message a wake-up: an estimate every batch (5 ms), as a live node that
            # keeps up publishes them (the in-process executor would group them)
            parameter_overrides=_params(
                "speed_estimator", {"estimator.method": "flux_pll", "max_group": 1}
            ),
        )
    )
    sim = ctx.add(
        MotorSimNode(
            context=ctx.context,
            parameter_overrides=_params(
                "motor_sim",
                {
                    "scenario.duration": 2.0,
                    # real time: the estimator publishes every batch (5 ms), as live
                    "real_time_factor": 1.0,
                    "wait_for_subscribers": 1,
                    "encoder.rate": 1000.0,
                    "encoder.fault": "stuck",
                    "encoder.fault_at": FAULT_AT,
                },
            ),
        )
    )
    ok = ctx.spin_until(lambda: sim.done and states and states[-1][0] > 1.99, timeout=60.0)
    g = guard.guard
    assert ok, (sim.done, states[-1:], g.source, g.fault, g.switches, guard.counts)
    assert g.fault == "stuck" and g.source == "estimate" and g.switches == 1
    # detected within the residual's crossing (0.35 rad / 235 rad/s = 1.5 ms) + 2
    # encoder samples, and the estimate's period (a batch of 20 at 4 kHz: 5 ms)
    assert FAULT_AT <= g.since <= FAULT_AT + 0.0015 + 0.002 + 0.005, g.since
    t = np.array([x[0] for x in states])
    pos = np.array([x[1] for x in states])
    vel = np.array([x[2] for x in states])
    tt = np.array([x[0] for x in truth])
    # no step at the switch (readings are published once judged: what the stuck encoder
    # said after the last agreed state never is): consecutive positions differ by the
    # rotor's motion over the interval (at most 78.5 rad/s x its length), 0.05 rad more
    steps = np.abs(np.diff(pos)) - 80.0 * np.diff(t)
    around = (t[1:] > FAULT_AT - 0.05) & (t[1:] < FAULT_AT + 0.1)
    assert steps[around].max() < 0.05, steps[around].max()
    # and the speed makes no step of more than 1 % there
    dv = np.abs(np.diff(vel))[around & (t[1:] > FAULT_AT)]
    assert dv.max() < 0.01 * 78.5 or dv.max() == 0.0, dv.max()
    # the speed from 20 ms after the switch within 1 % of the truth
    after = t > g.since + 0.02
    w_true = np.interp(t[after], tt, [x[2] for x in truth])
    assert np.max(np.abs(vel[after] / w_true - 1.0)) < 0.01
    # the position goes on with the rotor (an offset: the encoder's last count and the
    # estimate's delay, constant)
    p_true = np.interp(t[after], tt, [x[1] for x in truth])
    drift = (pos[after] - p_true) - (pos[after] - p_true)[0]
    assert np.abs(drift).max() < 0.02
    # before the fault: no alarm, the encoder's counts
    before = t < FAULT_AT
    q = 2 * math.pi / 4096
    assert np.allclose(pos[before] / q, np.round(pos[before] / q), atol=1e-6)


def test_bad_messages_are_counted_never_fatal(ros_single):
    import rclpy

    ctx = ros_single
    guard = ctx.add(
        EncoderGuardNode(
            context=ctx.context,
            parameter_overrides=[
                Parameter("n_p", value=3),
                Parameter("encoder_joint", value="rotor"),
            ],
        )
    )
    node = ctx.add(rclpy.create_node("hostile", context=ctx.context))
    pub_e = node.create_publisher(JointState, "encoder/joint_state", data_qos(10))
    pub_v = node.create_publisher(JointState, "estimator/joint_state", data_qos(10))
    assert ctx.spin_until(
        lambda: pub_e.get_subscription_count() and pub_v.get_subscription_count(), 30.0
    )
    # empty, a wrong joint name, the joint without a position
    bad = [JointState(), JointState(name=["other"], position=[1.0])]
    bad.append(JointState(name=["a", "rotor"], position=[1.0]))
    for m in bad:
        pub_e.publish(m)
    pub_v.publish(JointState())  # no velocity
    pub_v.publish(JointState(name=["rotor"], velocity=[float("nan")]))
    assert ctx.spin_until(
        lambda: guard.counts["bad_encoder"] == 3 and guard.counts["bad_estimate"] == 2, 30.0
    ), guard.counts
    assert guard.guard.switches == 0


def test_the_demo_shows_the_switch(tmp_path):
    """sensorless_demo --encoder-fault: the live pipeline with the guard prints the switch."""
    import subprocess
    import sys

    from helpers import new_domain_id, release_domain_id

    domain = new_domain_id()
    try:
        out = subprocess.run(
            [
                sys.executable,
                "-m",
                "sensorless_speed_ros.cli.sensorless_demo",
                "--params",
                str(CONFIG),
                "--encoder-fault",
                "stuck",
                "--rtf",
                "1",
                "--no-record",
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
    finally:
        release_domain_id(domain)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    section = out.stdout.split("encoder_guard:", 1)[1]
    assert "encoder fault 'stuck'" in section, out.stdout[-3000:]
