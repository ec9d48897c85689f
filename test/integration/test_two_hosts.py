"""Two hosts: two network namespaces joined by a veth pair with link-local addresses.

The test makes the namespaces and removes them itself; every process runs inside one of
them (or on loopback), so nothing is sent to any other address. Skipped, with the
reason, where namespaces cannot be made (not root, no `ip`, no permission).

(a) a fleet validation with the dask scheduler and the client on host A and the only
    worker on host B: the rows equal single-bag runs here;
(b) the live pipeline with motor_sim on host A and speed_estimator on host B
    (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET): every sample is used and the estimate equals
    the core's on the same samples.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import ROOT, SHORT_STEP, Proc, new_domain_id, params, release_domain_id
from sensorless_speed.estimators import estimate
from sensorless_speed.params import DriveParams, EstimatorParams, MotorParams
from sensorless_speed.scenarios import paper_step
from sensorless_speed.simulate import simulate
from sensorless_speed_ros.cli import speed_validate

from sensorless_speed_ros import convert as cv

HOST_A, HOST_B = "169.254.77.1", "169.254.77.2"
HERE = Path(__file__).resolve().parent


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=20)


@pytest.fixture
def two_hosts():
    """(namespace A, namespace B), joined by a veth pair; removed at teardown."""
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root")
    if shutil.which("ip") is None:
        pytest.skip("no `ip` command (iproute2) to make network namespaces")
    tag = f"{os.getpid() % 100000}"
    ns_a, ns_b = f"sst{tag}a", f"sst{tag}b"
    veth_a, veth_b = f"sv{tag}a", f"sv{tag}b"
    made = []
    try:
        for ns in (ns_a, ns_b):
            _ip("netns", "add", ns)
            made.append(ns)
        _ip("link", "add", veth_a, "type", "veth", "peer", "name", veth_b)
        _ip("link", "set", veth_a, "netns", ns_a)
        _ip("link", "set", veth_b, "netns", ns_b)
        for ns, dev, addr in ((ns_a, veth_a, HOST_A), (ns_b, veth_b, HOST_B)):
            _ip("-n", ns, "addr", "add", f"{addr}/24", "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up", "multicast", "on")
            _ip("-n", ns, "link", "set", "lo", "up")
            # DDS discovery multicast stays on the veth
            _ip("-n", ns, "route", "add", "239.0.0.0/8", "dev", dev)
    except (subprocess.CalledProcessError, OSError) as exc:
        for ns in made:
            subprocess.run(["ip", "netns", "del", ns], check=False, capture_output=True)
        err = getattr(exc, "stderr", b"") or b""
        pytest.skip(f"cannot make network namespaces here: {err.decode().strip() or exc}")
    try:
        yield ns_a, ns_b
    finally:
        for ns in made:  # removes the veth pair with them
            subprocess.run(["ip", "netns", "del", ns], check=False, capture_output=True)


def _in(ns: str, cmd: list[str]) -> list[str]:
    return ["ip", "netns", "exec", ns, *cmd]


def _wait_line(proc: Proc, pattern: str, timeout: float = 60.0) -> re.Match:
    """Poll a child's log until a line matches ``pattern`` (its readiness signal)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = re.search(pattern, proc.output())
        if m:
            return m
        if not proc.alive():
            break
        time.sleep(0.05)
    raise AssertionError(f"no {pattern!r} in: {proc.output()[-3000:]}")


def test_fleet_with_the_worker_on_the_other_host(two_hosts, tmp_path):
    ns_a, ns_b = two_hosts
    bags = []
    for name in ("paper_step", "constant_matched"):
        shutil.copytree(ROOT / "bags" / name, tmp_path / name)
        bags.append(str(tmp_path / name))
    single = {}
    for bag in bags:
        report = tmp_path / f"{Path(bag).name}.json"
        assert speed_validate.main([bag, "--method", "frequency", "--json", str(report)]) == 0
        single[bag] = json.loads(report.read_text())
    dask = str(Path(sys.executable).with_name("dask"))
    env = dict(os.environ)
    started = []
    try:
        scheduler = Proc(
            _in(ns_a, [dask, "scheduler", "--host", HOST_A, "--port", "0", "--no-dashboard"]),
            env,
            tmp_path / "scheduler.log",
        )
        started.append(scheduler)
        address = _wait_line(scheduler, r"Scheduler at:\s+(tcp://[\d.]+:\d+)").group(1)
        assert address.startswith(f"tcp://{HOST_A}:")
        worker = Proc(
            _in(
                ns_b,
                [
                    dask,
                    "worker",
                    address,
                    "--host",
                    HOST_B,
                    "--nworkers",
                    "1",
                    "--nthreads",
                    "1",
                    "--no-dashboard",
                ],
            ),
            env,
            tmp_path / "worker.log",
        )
        started.append(worker)
        _wait_line(worker, rf"Start worker at:\s+tcp://{re.escape(HOST_B)}:")
        _wait_line(worker, r"Registered to")
        report = tmp_path / "fleet.json"
        client = subprocess.run(
            _in(
                ns_a,
                [
                    "speed_validate",
                    *bags,
                    "--method",
                    "frequency",
                    "--scheduler",
                    address,
                    "--json",
                    str(report),
                ],
            ),
            capture_output=True,
            text=True,
            timeout=300,
            env=env,
            check=False,
        )
        assert client.returncode == 0, client.stderr[-3000:]
        rows = {}
        for row in json.loads(report.read_text()):
            rows.setdefault(row.pop("bag"), []).append(row)
        assert rows == single
    finally:
        for p in reversed(started):
            p.stop(timeout=15.0)


PROBE = """
import sys
sys.path.insert(0, {helpers!r})
from helpers import DiagProbe, RosContext
ctx = RosContext({domain})
probe = DiagProbe(ctx)
print("probe ready", flush=True)
ok = ctx.spin_until(lambda: probe.value("speed_estimator", "samples_used") >= {target}, 90.0)
print("samples_used", int(probe.value("speed_estimator", "samples_used")), flush=True)
ctx.close()
"""


def test_live_pipeline_across_the_two_hosts(two_hosts, tmp_path):
    ns_a, ns_b = two_hosts
    domain = new_domain_id()
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID=str(domain),
        ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET",
        RMW_IMPLEMENTATION=env.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp"),
        PYTHONUNBUFFERED="1",
    )
    n = 3001  # SHORT_STEP: 3 s at 1 kHz
    started = []
    try:
        est = Proc(
            _in(
                ns_b,
                [
                    sys.executable,
                    "-m",
                    "sensorless_speed_ros.nodes.speed_estimator",
                    "--ros-args",
                    *params({"estimator.method": "frequency"}),
                ],
            ),
            env,
            tmp_path / "estimator.log",
        )
        started.append(est)
        probe = Proc(
            _in(
                ns_b,
                [sys.executable, "-c", PROBE.format(helpers=str(HERE), domain=domain, target=n)],
            ),
            env,
            tmp_path / "probe.log",
        )
        started.append(probe)
        _wait_line(probe, r"probe ready")
        sim = Proc(
            _in(
                ns_a,
                [
                    sys.executable,
                    "-m",
                    "sensorless_speed_ros.nodes.motor_sim",
                    "--ros-args",
                    *params({**SHORT_STEP, "real_time_factor": "5.0", "wait_for_subscribers": "1"}),
                ],
            ),
            env,
            tmp_path / "sim.log",
        )
        started.append(sim)
        assert sim.wait(90) == 0, sim.output()
        used = int(_wait_line(probe, r"samples_used (\d+)", timeout=90.0).group(1))
        assert used == n, est.output()
        est.stop(timeout=15.0)
        m = _wait_line(est, r"stopped: (\d+) samples in, (\d+) used.*omega_hat ([-\d.]+) rad/s")
        assert int(m.group(1)) == n and int(m.group(2)) == n
        s = simulate(paper_step(duration=3.0, step_time=2.0), MotorParams(), DriveParams(), 1000.0)
        ns = np.array([cv.sec_to_ns(t) for t in s.t], dtype=np.int64)
        core = estimate(
            ns / 1e9, s.i_ab, s.v_ab, MotorParams(), EstimatorParams(method="frequency")
        )
        assert float(m.group(3)) == pytest.approx(core.omega_hat[-1], abs=2e-6)
    finally:
        for p in reversed(started):
            p.stop(timeout=15.0)
        release_domain_id(domain)
