"""A recording whose stamps restart (a simulation restart): the reader keeps both runs
in recording order, speed_validate resets once like the live node, and live == offline."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import RosContext
from rclpy.serialization import serialize_message
from sensorless_speed.params import DriveParams, EstimatorParams, MotorParams
from sensorless_speed.scenarios import constant
from sensorless_speed.simulate import simulate
from sensorless_speed_ros.cli import speed_validate
from test_nodes_inprocess import Probe

from sensorless_speed_ros import bag as bg
from sensorless_speed_ros import convert as cv

FS = 500.0


@pytest.fixture(scope="module")
def restart_bag(tmp_path_factory):
    """Per-sample pairs of two runs (xi0 60 then 45 rad/s), stamps from 0 in each."""
    path = tmp_path_factory.mktemp("restart") / "bag"
    runs = [
        simulate(constant(xi0=xi0, duration=8.0), MotorParams(), DriveParams(A0=a0), FS)
        for xi0, a0 in ((60.0, 60.0), (45.0, 45.0))
    ]
    w = bg.open_writer(path)
    ci = bg.add_topic(w, cv.TOPIC_CURRENT, bg.SUITE_TOPICS[cv.TOPIC_CURRENT])
    cvv = bg.add_topic(w, cv.TOPIC_VOLTAGE, bg.SUITE_TOPICS[cv.TOPIC_VOLTAGE])
    ct = bg.add_topic(w, cv.TOPIC_TRUTH, bg.SUITE_TOPICS[cv.TOPIC_TRUTH])
    log = 10**9  # recording time keeps increasing across the restart
    for s in runs:
        ns = [cv.sec_to_ns(t) for t in s.t.tolist()]
        for k, stamp in enumerate(ns):
            log += 1000
            w.write(ci, log, serialize_message(cv.vector3_stamped(stamp, *s.i_ab[k])))
            w.write(cvv, log + 1, serialize_message(cv.vector3_stamped(stamp, *s.v_ab[k])))
            if k % 10 == 0:
                msg = cv.joint_state_msg(stamp, s.theta[k], s.omega[k], s.tau_e[k])
                w.write(ct, log + 2, serialize_message(msg))
    w.close()
    return path, runs


def test_reader_keeps_both_runs_in_recording_order(restart_bag):
    path, runs = restart_bag
    s = bg.read_samples(path)
    n = runs[0].t.shape[0]
    assert s.ns.shape[0] == 2 * n  # stamp-sorted pairing merged them into n
    np.testing.assert_array_equal(s.ns[:n], s.ns[n:])
    np.testing.assert_array_equal(s.i_ab[:n], runs[0].i_ab)
    np.testing.assert_array_equal(s.i_ab[n:], runs[1].i_ab)


def test_validate_resets_once_and_scores_the_last_run(restart_bag):
    path, runs = restart_bag
    samples = bg.read_samples(path)
    rows, est, _, _ = speed_validate.validate(
        samples, MotorParams(), EstimatorParams(), ["frequency", "paper"]
    )
    for r in rows:
        assert (r["resets"], r["runs"]) == (1, 2)
        assert r["samples"] == 2 * runs[0].t.shape[0]
    freq = rows[0]
    # the truth of the second run, matched run by run (not the first run's 20 rad/s)
    second = runs[1]
    truth = float(np.mean(second.omega[second.t >= second.t[-1] - 1.0]))
    assert 14.0 < truth < 15.0
    assert freq["omega_true_final"] == pytest.approx(truth, rel=1e-5)  # truth every 10th
    assert freq["omega_hat_final"] == pytest.approx(truth, rel=1e-3)
    assert len(est["frequency"]) == samples.ns.shape[0]


def test_player_into_estimator_equals_validate_across_the_restart(restart_bag, procs, domain):
    path, _ = restart_bag
    est = procs.start(
        "sensorless_speed_ros.nodes.speed_estimator", ["-p", "estimator.method:=frequency"]
    )
    ctx = RosContext(domain)
    try:
        probe = Probe(ctx)
        assert probe.wait_ready(ctx), est.output()  # or the estimates may go unheard
        player = procs.start(
            "sensorless_speed_ros.nodes.bag_player",
            ["-p", f"bag:={path}", "-p", "rate:=0.0", "-p", "wait_for_subscribers:=1"],
        )
        assert ctx.spin_until(lambda: not player.alive(), 60.0), player.output()
        last = cv.sec_to_ns(8.0)
        assert ctx.spin_until(
            lambda: (
                len(probe.speed) > 1
                and probe.speed[-1][0] == last
                and probe.diag
                and probe.diag[-1][2].get("resets") == "1"
            ),
            15.0,
        ), (
            probe.speed[-3:],
            probe.diag[-1:] if probe.diag else None,
            player.output(),
            est.output(),
        )
    finally:
        ctx.close()
    samples = bg.read_samples(path)
    _, arrays, _, _ = speed_validate.validate(
        samples, MotorParams(), EstimatorParams(), ["frequency"]
    )
    code = est.stop()
    assert probe.speed[-1][1] == pytest.approx(arrays["frequency"][-1], abs=1e-9), est.output()
    assert code == 0
