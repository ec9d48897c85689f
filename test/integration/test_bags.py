"""Recording, replay and offline validation of bags; bad bags."""

from __future__ import annotations

import json
import shutil
import signal

import numpy as np
import pytest
from helpers import DiagProbe, RosContext, params, wait_recorded
from rosbags.rosbag2 import Reader
from sensorless_speed_ros.cli import speed_validate
from test_nodes_inprocess import Probe, offline

from sensorless_speed_ros import bag as bg


def _validate(args, capsys):
    code = speed_validate.main([str(a) for a in args])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_recorded_bag_validates_like_the_core(recorded_bag, tmp_path, capsys):
    out = tmp_path / "v.json"
    code, table, _ = _validate(
        [
            recorded_bag,
            "--method",
            "paper",
            "--method",
            "frequency",
            "--json",
            out,
            "--plot",
            tmp_path / "v.png",
        ],
        capsys,
    )
    assert code == 0
    rows = {r["method"]: r for r in json.loads(out.read_text())}
    assert rows["paper"]["samples"] == 3001  # nothing lost between sim and bag
    s, r = offline()
    assert rows["paper"]["omega_hat_final"] == pytest.approx(
        np.mean(r.omega_hat[s.t >= s.t[-1] - 1.0]), abs=1e-9
    )
    # Truth is recorded every 10th sample and interpolated onto the samples.
    w_true = np.interp(s.t, s.t[::10], s.omega[::10])
    assert rows["paper"]["omega_true_final"] == pytest.approx(
        np.mean(w_true[s.t >= s.t[-1] - 1.0]), abs=1e-9
    )
    _, rf = offline(method="frequency")
    assert rows["frequency"]["omega_hat_final"] == pytest.approx(
        np.mean(rf.omega_hat[s.t >= s.t[-1] - 1.0]), abs=1e-9
    )
    assert abs(rows["frequency"]["final_error"]) < 0.05 * abs(rows["paper"]["final_error"])
    assert (tmp_path / "v.png").stat().st_size > 10_000
    assert "| paper | 3001 |" in table
    # Same method, same samples, same numbers: rerun gives identical JSON.
    _validate(
        [recorded_bag, "--method", "paper", "--method", "frequency", "--json", tmp_path / "w.json"],
        capsys,
    )
    assert json.loads((tmp_path / "w.json").read_text()) == json.loads(out.read_text())


def test_bag_is_rosbag2_with_definitions_and_qos(recorded_bag):
    meta = (recorded_bag / "metadata.yaml").read_text()
    assert "version: 9" in meta and "storage_identifier: mcap" in meta
    assert "offered_qos_profiles" in meta and "RIHS01_" in meta
    with Reader(recorded_bag) as r:
        topics = r.topics
        assert topics["/motor/samples_ab"].msgcount == 61
        assert topics["/motor/samples_ab"].msgtype == "std_msgs/msg/Float64MultiArray"
        assert "float64[] data" in topics["/motor/samples_ab"].msgdef.data


def test_player_into_estimator_equals_validate(recorded_bag, procs, domain, capsys, tmp_path):
    est = procs.start("sensorless_speed_ros.nodes.speed_estimator", [])
    ctx = RosContext(domain)
    try:
        probe = Probe(ctx)
        assert probe.wait_ready(ctx), est.output()  # or the estimates may go unheard
        player = procs.start(
            "sensorless_speed_ros.nodes.bag_player",
            ["-p", f"bag:={recorded_bag}", "-p", "rate:=0.0", "-p", "wait_for_subscribers:=1"],
        )
        assert ctx.spin_until(lambda: not player.alive(), 60.0), player.output()
        assert ctx.spin_until(lambda: probe.speed and probe.speed[-1][0] == 3_000_000_000, 10.0)
    finally:
        ctx.close()
    assert player.wait(1) == 0
    samples = bg.read_samples(recorded_bag)
    _rows, est_arrays, _, _ = speed_validate.validate(
        samples, *speed_validate.load_settings(None)[:2], ["paper"]
    )
    assert probe.speed[-1][1] == pytest.approx(est_arrays["paper"][-1], abs=1e-9)
    assert est.stop() == 0


def test_per_sample_recording_round_trip(procs, tmp_path, capsys, domain):
    bag = tmp_path / "pairs"
    ctx = RosContext(domain)
    probe = DiagProbe(ctx)
    rec = procs.start(
        "sensorless_speed_ros.nodes.bag_recorder",
        ["-p", f"output:={bag}", "-p", "storage:=sqlite3"],
    )
    sim = procs.start(
        "sensorless_speed_ros.nodes.motor_sim",
        params(
            {
                "scenario.duration": "2.0",
                "scenario.step_time": "1.0",
                "sample_rate": "200.0",
                "real_time_factor": "2.0",
                "wait_for_subscribers": "1",
            }
        ),
    )
    assert sim.wait(60) == 0, sim.output()
    counts = {"motor/current_ab": 401, "motor/voltage_ab": 401, "motor/joint_state": 41}
    try:
        assert wait_recorded(ctx, probe, counts, 30.0), probe.last
    finally:
        ctx.close()
    assert rec.stop() == 0, rec.output()
    assert list(bag.glob("*.db3"))
    code, _, _ = _validate([bag, "--json", tmp_path / "p.json"], capsys)
    assert code == 0
    row = json.loads((tmp_path / "p.json").read_text())[0]
    _, r = offline(duration=2.0, step_time=1.0, sample_rate=200.0)
    assert row["samples"] == 401
    assert row["omega_hat_final"] == pytest.approx(np.mean(r.omega_hat[-201:]), abs=1e-9)


def test_sigterm_mid_run_leaves_a_readable_bag(procs, tmp_path, capsys, domain):
    bag = tmp_path / "cut"
    ctx = RosContext(domain)
    probe = DiagProbe(ctx)
    rec = procs.start("sensorless_speed_ros.nodes.bag_recorder", ["-p", f"output:={bag}"])
    sim = procs.start(
        "sensorless_speed_ros.nodes.motor_sim",
        params(
            {
                "scenario.duration": "0.0",
                "batch_size": "50",
                "real_time_factor": "5.0",
                "wait_for_subscribers": "1",
            }
        ),
    )
    try:  # SIGTERM once the recorder has written real data, however slow the machine
        assert wait_recorded(ctx, probe, {"motor/samples_ab": 20}, 60.0), probe.last
    finally:
        ctx.close()
    rec.signal(signal.SIGTERM)
    assert rec.wait(15) == 0, rec.output()
    sim.stop()
    code, table, err = _validate([bag], capsys)
    assert code == 0 and "| paper |" in table, err + rec.output() + sim.output()


def test_recording_twice_gives_identical_data(procs, tmp_path, domain):
    bags = []
    ctx = RosContext(domain)
    probe = DiagProbe(ctx)
    for k in range(2):
        bag = tmp_path / f"det{k}"
        rec = procs.start(
            "sensorless_speed_ros.nodes.bag_recorder",
            ["-p", f"output:={bag}", "-p", "topics:=[motor/samples_ab, motor/joint_state]"],
            name=f"rec{k}",
        )
        sim = procs.start(
            "sensorless_speed_ros.nodes.motor_sim",
            params(
                {
                    "scenario.name": "paper_noise",
                    "scenario.duration": "1.0",
                    "batch_size": "100",
                    "real_time_factor": "0.0",
                    "seed": "7",
                    "wait_for_subscribers": "1",
                }
            ),
            name=f"sim{k}",
        )
        assert sim.wait(60) == 0
        counts = {"motor/samples_ab": 11, "motor/joint_state": 101}
        assert wait_recorded(ctx, probe, counts, 30.0), probe.last
        probe.last.clear()  # the next recorder reports afresh
        assert rec.stop() == 0
        bags.append(bag)
    ctx.close()

    def content(bag):
        with Reader(bag) as r:
            return sorted((c.topic, ts, bytes(raw)) for c, ts, raw in r.messages())

    a, b = content(bags[0]), content(bags[1])
    assert len(a) == 11 + 101 and a == b  # 11 batches of 100, truth every 10th


def test_recorder_refuses_to_overwrite(procs, recorded_bag, tmp_path):
    target = tmp_path / "exists"
    shutil.copytree(recorded_bag, target)
    p = procs.start("sensorless_speed_ros.nodes.bag_recorder", ["-p", f"output:={target}"])
    assert p.wait(20) == 2
    assert "exists" in p.output() and "overwrite" in p.output()
    assert (target / "metadata.yaml").read_text() == (recorded_bag / "metadata.yaml").read_text()


def _chatter_bag(path):
    w = bg.open_writer(path)
    conn = w.add_connection("/chatter", "std_msgs/msg/String", typestore=bg.TYPESTORE)
    String = bg.TYPESTORE.types["std_msgs/msg/String"]
    for k in range(5):
        w.write(
            conn, k, bg.TYPESTORE.serialize_cdr(String(data=f"hello {k}"), "std_msgs/msg/String")
        )
    w.close()


def _current_only_bag(path):
    w = bg.open_writer(path)
    conn = bg.add_topic(w, "motor/current_ab", "geometry_msgs/msg/Vector3Stamped")
    from sensorless_speed_ros import convert as cv

    for k in range(5):
        msg = cv.vector3_stamped(k * 1_000_000, 1.0, 2.0)
        from rclpy.serialization import serialize_message

        w.write(conn, k * 1_000_000, serialize_message(msg))
    w.close()


@pytest.mark.parametrize(
    "case", ["missing", "empty_dir", "truncated", "chatter", "current_only", "garbage_file"]
)
def test_bad_bags_exit_2_with_one_line(case, tmp_path, recorded_bag, capsys):
    path = tmp_path / case
    expect = {
        "missing": "no such file",
        "empty_dir": "not a rosbag2 bag",
        "truncated": "nothing to read",
        "chatter": "no usable topics",
        "current_only": "method paper needs the voltage",
        "garbage_file": "not an mcap file",
    }[case]
    if case == "empty_dir":
        path.mkdir()
    elif case == "truncated":
        shutil.copytree(recorded_bag, path)
        f = next(path.glob("*.mcap"))
        data = f.read_bytes()
        f.write_bytes(data[:5])  # inside the magic: nothing to recover (see test_recovery)
    elif case == "chatter":
        _chatter_bag(path)
    elif case == "current_only":
        _current_only_bag(path)
    elif case == "garbage_file":
        path = tmp_path / "x.mcap"
        path.write_bytes(b"not an mcap file at all")
    code, out, err = _validate([path], capsys)
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("note:")]
    assert code == 2
    assert len(lines) == 1 and expect in lines[0] and "Traceback" not in err, err
    assert out == ""
