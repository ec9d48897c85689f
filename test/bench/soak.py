"""Soak: the live pipeline for 10 minutes, per-sample at 1 kHz plus batches at 20 kHz.

    python test/bench/soak.py [SECONDS]       (make soak; not part of CI or make bench)

Two pipelines side by side, each motor_sim -> speed_estimator in its own
namespace: /pairs (per-sample pairs, 1 kHz) and /batched (batches of 200,
20 kHz), both at real time. Records every diagnostics status of both
estimators and their resident memory every 5 s, and reports lost pairs,
missing/rejected samples, the levels seen after warm-up and the memory
growth after warm-up (the first 60 s).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray

WARMUP = 60.0


def _rss_kib(pid: int) -> int:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def main(seconds: float = 600.0) -> list[str]:
    env = dict(
        os.environ,
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_DOMAIN_ID=os.environ.get("ROS_DOMAIN_ID", "49"),
        PYTHONUNBUFFERED="1",
    )
    py = sys.executable
    procs: dict[str, subprocess.Popen] = {}

    def start(name, module, args):
        procs[name] = subprocess.Popen(
            [py, "-m", module, "--ros-args", *args],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )

    rclpy.init(domain_id=int(env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("soak_monitor")
    diags: dict[str, list] = {"pairs": [], "batched": []}

    def on_diag(ns):
        def cb(msg):
            for st in msg.status:
                if st.name.startswith("speed_estimator"):
                    diags[ns].append(
                        (
                            time.monotonic(),
                            st.level[0],
                            st.message,
                            {kv.key: kv.value for kv in st.values},
                        )
                    )

        return cb

    for ns in diags:
        node.create_subscription(DiagnosticArray, f"/{ns}/diagnostics", on_diag(ns), 50)
    rss: dict[str, list] = {"pairs": [], "batched": []}
    try:
        for ns in diags:
            start(f"est_{ns}", "sensorless_speed_ros.nodes.speed_estimator", ["-r", f"__ns:=/{ns}"])
        time.sleep(1.0)
        start(
            "sim_pairs",
            "sensorless_speed_ros.nodes.motor_sim",
            [
                "-r",
                "__ns:=/pairs",
                "-p",
                "scenario.name:=constant",
                "-p",
                "scenario.duration:=0.0",
                "-p",
                "sample_rate:=1000.0",
                "-p",
                "batch_size:=1",
                "-p",
                "wait_for_subscribers:=1",
            ],
        )
        start(
            "sim_batched",
            "sensorless_speed_ros.nodes.motor_sim",
            [
                "-r",
                "__ns:=/batched",
                "-p",
                "scenario.name:=constant",
                "-p",
                "scenario.duration:=0.0",
                "-p",
                "sample_rate:=20000.0",
                "-p",
                "batch_size:=200",
                "-p",
                "wait_for_subscribers:=1",
            ],
        )
        t0 = time.monotonic()
        next_rss = t0
        while time.monotonic() - t0 < seconds:
            rclpy.spin_once(node, timeout_sec=0.1)
            if time.monotonic() >= next_rss:
                next_rss += 5.0
                for ns in rss:
                    rss[ns].append((time.monotonic() - t0, _rss_kib(procs[f"est_{ns}"].pid)))
            if int(time.monotonic() - t0) % 60 == 0 and time.monotonic() - t0 > 1:
                print(f"  soak {time.monotonic() - t0:5.0f} s", file=sys.stderr, flush=True)
                time.sleep(1.0)
        for name in ("sim_pairs", "sim_batched"):
            os.kill(procs[name].pid, signal.SIGINT)
        end = time.monotonic() + 3
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        for p in procs.values():
            if p.poll() is None:
                os.kill(p.pid, signal.SIGINT)
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                os.kill(p.pid, signal.SIGKILL)
                p.wait()
        node.destroy_node()
        rclpy.shutdown()
    lines = [
        f"### Soak: {seconds:g} s live, per-sample pairs at 1 kHz + batches at 20 kHz",
        "",
        "| pipeline | samples in | unpaired | missing | rejected | levels after warm-up "
        "(while running) | RSS after warm-up -> end [MiB] |",
        "|---|---|---|---|---|---|---|",
    ]
    for ns in diags:
        d = diags[ns]
        t_first = d[0][0] if d else 0
        running = [x for x in d if x[0] - t_first > WARMUP and "no input" not in x[2]]
        last = d[-1][3] if d else {}
        levels = sorted({x[1] for x in running})
        names = ",".join({0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}[v] for v in levels)
        warm = [r for t, r in rss[ns] if t >= WARMUP]
        growth = f"{warm[0] / 1024:.1f} -> {warm[-1] / 1024:.1f}" if warm else "n/a"
        lines.append(
            f"| /{ns} | {last.get('samples_in')} | {last.get('samples_unpaired')} | "
            f"{last.get('samples_missing')} | {last.get('samples_rejected')} | "
            f"{names or 'none'} ({len(running)} statuses) | {growth} |"
        )
        bad = [x[2] for x in running if x[1] != 0]
        if bad:
            lines.append(f"|  | first non-OK status: {bad[0]} | | | | | |")
    return lines


if __name__ == "__main__":
    print("\n".join(main(float(sys.argv[1]) if len(sys.argv) > 1 else 600.0)))
