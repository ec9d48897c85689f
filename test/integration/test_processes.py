"""The entry points as separate processes, as a user runs them; torn down by PID."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest
from helpers import INSTALL_LIB, SHORT_STEP, RosContext, params, wait_for_output
from test_nodes_inprocess import REQUIRED_KEYS, Probe, offline

EXECUTABLES = [
    "motor_sim",
    "speed_estimator",
    "speed_estimator_managed",
    "bag_recorder",
    "bag_player",
    "speed_validate",
    "sensorless_demo",
    "speed_compare",
    "bag_reindex",
]


def test_install_tree_holds_every_executable():
    for name in EXECUTABLES:
        path = INSTALL_LIB / name
        assert path.is_file() and os.access(path, os.X_OK), path
        assert f"'{name}'" in path.read_text()  # the console_scripts entry point


def test_sim_and_estimator_processes(procs, domain):
    est = procs.start(
        "sensorless_speed_ros.nodes.speed_estimator", ["-p", "diagnostics_period:=0.25"]
    )
    ctx = RosContext(domain)
    try:
        probe = Probe(ctx)
        assert probe.wait_ready(ctx), est.output()  # or the estimates may go unheard
        sim = procs.start(
            "sensorless_speed_ros.nodes.motor_sim",
            params(
                {
                    **SHORT_STEP,
                    "real_time_factor": "0.0",
                    "wait_for_subscribers": "1",
                }
            ),
        )
        assert ctx.spin_until(lambda: not sim.alive(), 60.0), sim.output()
        assert sim.wait(1) == 0
        assert ctx.spin_until(lambda: probe.speed and probe.speed[-1][0] == 3_000_000_000, 10.0)
        ctx.spin_until(lambda: probe.diag and probe.diag[-1][2].get("samples_in") == "3001", 5.0)
    finally:
        ctx.close()
    _, r = offline()
    assert probe.speed[-1][1] == pytest.approx(r.omega_hat[-1], abs=1e-9)
    assert REQUIRED_KEYS <= set(probe.diag[-1][2])
    assert est.stop() == 0
    assert "stopped: 3001 samples in, 3001 used, 0 rejected" in est.output()


@pytest.mark.parametrize("name", ["motor_sim", "speed_estimator", "bag_recorder"])
def test_each_node_starts_and_stops_on_sigint(procs, tmp_path, name):
    extra = {
        "motor_sim": ["-p", "scenario.duration:=0.0", "-p", "sample_rate:=100.0"],
        "speed_estimator": [],
        "bag_recorder": ["-p", f"output:={tmp_path / 'bag'}"],
    }[name]
    p = procs.run([str(INSTALL_LIB / name), "--ros-args", *extra], name)
    ready = {"motor_sim": "scenario ", "speed_estimator": "method ", "bag_recorder": "recording "}
    assert wait_for_output(p, ready[name], 30.0), p.output()  # its start-up log line
    assert p.alive(), p.output()
    p.signal(signal.SIGINT)
    assert p.wait(15) == 0, p.output()
    if name == "bag_recorder":
        assert (tmp_path / "bag" / "metadata.yaml").is_file()


def test_player_starts_and_stops(procs, tmp_path, recorded_bag):
    p = procs.run(
        [
            str(INSTALL_LIB / "bag_player"),
            "--ros-args",
            "-p",
            f"bag:={recorded_bag}",
            "-p",
            "loop:=true",
            "-p",
            "rate:=1.0",
        ],
        "bag_player",
    )
    assert wait_for_output(p, "playing", 30.0), p.output()
    assert p.alive(), p.output()
    p.signal(signal.SIGTERM)
    assert p.wait(15) == 0, p.output()


@pytest.mark.parametrize(
    ("name", "args", "fragment"),
    [
        ("speed_estimator", ["-p", "motor.L:=-1.0"], "motor.L"),
        ("speed_estimator", ["-p", "estimator.method:=kalman"], "estimator.method"),
        ("motor_sim", ["-p", "motor.n_p:=2.5"], "motor.n_p"),
        ("motor_sim", ["-p", "scenario.name:=nope"], "scenario.name"),
        ("motor_sim", ["-p", "sample_rate:=-5.0"], "sample_rate"),
        ("bag_recorder", [], "output"),
        ("bag_player", ["-p", "bag:=/nonexistent/bag"], "bag"),
    ],
)
def test_invalid_parameter_exits_2_with_one_line(procs, name, args, fragment):
    p = procs.run([str(INSTALL_LIB / name), "--ros-args", *args], name)
    assert p.wait(20) == 2
    lines = [ln for ln in p.output().splitlines() if ln.strip()]
    assert len(lines) == 1 and fragment in lines[0] and "Traceback" not in lines[0], lines


def test_cli_help_exits_0(procs):
    for name in ("speed_validate", "sensorless_demo"):
        p = procs.run([str(INSTALL_LIB / name), "--help"], name)
        assert p.wait(30) == 0 and "usage" in p.output()


def test_estimator_keeps_running_while_sim_restarts(procs, domain):
    # SIGKILL of motor_sim mid-run, restart: STALE, then reset and reconvergence.
    est = procs.start(
        "sensorless_speed_ros.nodes.speed_estimator",
        ["-p", "diagnostics_period:=0.25", "-p", "stale_timeout:=1.0"],
    )
    ctx = RosContext(domain)
    try:
        probe = Probe(ctx)
        sim_args = params(
            {
                "scenario.name": "paper_step",
                "scenario.duration": "0.0",
                "batch_size": "50",
                "real_time_factor": "2.0",
                "wait_for_subscribers": "1",
            }
        )
        sim = procs.start("sensorless_speed_ros.nodes.motor_sim", sim_args, name="sim1")
        assert ctx.spin_until(lambda: probe.speed and probe.speed[-1][0] > 2_000_000_000, 30.0)
        sim.signal(signal.SIGKILL)
        sim.wait(5)
        assert ctx.spin_until(lambda: probe.diag and probe.diag[-1][0] == 3, 5.0)
        n = len(probe.speed)
        procs.start("sensorless_speed_ros.nodes.motor_sim", sim_args, name="sim2")
        assert ctx.spin_until(
            lambda: len(probe.speed) > n and any(d[2].get("resets") == "1" for d in probe.diag),
            30.0,
        )
        assert ctx.spin_until(
            lambda: (
                probe.speed[-1][0] > 3_000_000_000
                and probe.speed[-1][0] < 10_000_000_000
                and abs(probe.speed[-1][1] - 23.976) < 0.01
            ),
            30.0,
        )
    finally:
        ctx.close()
    assert est.alive()
    assert np.isfinite([w for _, w, _ in probe.speed]).all()


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("- a\n- b\n", "must be a mapping"),
        ("speed_estimator:\n  ros__parameters:\n    motor: {L: [}\n", "not valid YAML"),
        ("speed_estimator:\n  ros__parameters:\n    motor: {Lq: 1.0}\n", "motor.Lq"),
        ("speed_estimator:\n  ros__parameters:\n    motor: {L: fast}\n", "motor.L"),
        ("speed_estimator:\n  ros__parameters:\n    estimator: {gain: [1, 2]}\n", "estimator.gain"),
        ("speed_estimator:\n  params: {}\n", "ros__parameters"),
        ("other_node:\n  ros__parameters:\n    x: 1\n", "no section"),
    ],
)
def test_bad_params_file_exits_2_with_one_line(procs, tmp_path, text, fragment):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    p = procs.run(
        [str(INSTALL_LIB / "speed_estimator"), "--ros-args", "--params-file", str(f)],
        "speed_estimator",
    )
    assert p.wait(20) == 2
    lines = [ln for ln in p.output().splitlines() if ln.strip()]
    assert len(lines) == 1 and fragment in lines[0] and "Traceback" not in p.output(), lines


def test_fast_sim_started_first_waits_for_the_estimator(procs, domain):
    # real_time_factor 0 with the default wait_for_subscribers (auto): nothing is
    # published before the estimator is there, whatever the start order
    sim = procs.start(
        "sensorless_speed_ros.nodes.motor_sim",
        params({**SHORT_STEP, "real_time_factor": "0.0"}),
    )
    assert wait_for_output(sim, "waiting for 1 subscriber", 30.0), sim.output()
    assert sim.alive()
    est = procs.start(
        "sensorless_speed_ros.nodes.speed_estimator", ["-p", "diagnostics_period:=0.25"]
    )
    ctx = RosContext(domain)
    try:
        probe = Probe(ctx)
        assert sim.wait(60) == 0, sim.output()
        assert ctx.spin_until(
            lambda: probe.diag and probe.diag[-1][2]["samples_in"] == "3001", 20.0
        ), probe.diag[-1:] if probe.diag else None
    finally:
        ctx.close()
    assert "acknowledged the first sample: starting" in sim.output()
    assert est.stop() == 0
