"""ROS benchmarks: subscription ceiling, estimator throughput, latency (same run).

- raw ceiling: the highest pair rate that one plain rclpy subscriber (separate
  process, SingleThreadedExecutor) receives without loss;
- speed_estimator: the highest pair rate it takes with zero lost pairs, and
  the batched topic's highest zero-loss sample rate;
- latency: stamp (wall clock) to estimator/speed arrival, p50 and p99, at
  1 kHz and 5 kHz pairs and 20 kHz in batches of 20, against a minimal echo
  node (ros_echo.py) in the same run.

Rates are tried in increasing order for SECONDS each; "zero loss" means every
sent sample was counted by the receiver.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SECONDS = 5.0
PAIR_RATES = [1000, 2000, 3000, 4000, 5000, 6000, 8000, 10000, 12000, 16000]
BATCH_RATES = [100_000, 200_000, 400_000, 800_000]


def _env() -> dict:
    return dict(
        os.environ,
        ROS_DOMAIN_ID=os.environ.get("ROS_DOMAIN_ID", "43"),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        PYTHONUNBUFFERED="1",
    )


def _start(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, *args],
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )


def _finish(p: subprocess.Popen, timeout: float = 30.0) -> str:
    try:
        out, _ = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.kill(p.pid, signal.SIGKILL)
        out, _ = p.communicate()
    return out


def _stop(p: subprocess.Popen) -> str:
    if p.poll() is None:
        os.kill(p.pid, signal.SIGINT)
    return _finish(p)


def _sent(out: str) -> int:
    return int(re.search(r"sent (\d+)", out).group(1))


def raw_pairs(rate: int) -> tuple[int, int]:
    sub = _start([str(HERE / "ros_raw_sub.py")])
    time.sleep(1.0)
    pub = _start([str(HERE / "ros_pub.py"), "pairs", str(rate), str(SECONDS)])
    sent = _sent(_finish(pub, 120))
    got = int(re.search(r"pairs (\d+)", _finish(sub, 30)).group(1))
    return sent, got


def estimator_run(mode: str, rate: int, extra: list[str] = ()) -> tuple[int, int]:
    est = _start(["-m", "sensorless_speed_ros.nodes.speed_estimator", "--ros-args"])
    time.sleep(1.0)
    pub = _start([str(HERE / "ros_pub.py"), mode, str(rate), str(SECONDS), *extra])
    sent = _sent(_finish(pub, 120))
    time.sleep(1.0)
    out = _stop(est)
    got = int(re.search(r"stopped: (\d+) samples in", out).group(1))
    return sent, got


def ceiling(fn, rates) -> tuple[int, list[tuple[int, int, int]]]:
    best, log = 0, []
    for r in rates:
        sent, got = fn(r)
        log.append((r, sent, got))
        print(f"  {fn.__name__} {r}: sent {sent}, received {got}", file=sys.stderr, flush=True)
        if got == sent:
            best = r
        else:
            break
    return best, log


def latency(
    receiver: str, mode: str = "pairs", rate: int = 1000, batch: int = 1, seconds: float = 5.0
) -> np.ndarray:
    """Stamp (wall clock) to estimator/speed arrival [ms] at a separate subscriber.

    ``receiver`` is ``speed_estimator`` or ``echo`` (ros_echo.py: republishes
    each input message as a speed, no estimation), fed by the same publisher.
    """
    import rclpy
    from geometry_msgs.msg import TwistWithCovarianceStamped
    from sensorless_speed_ros.nodes.common import data_qos

    from sensorless_speed_ros import convert as cv

    if receiver == "echo":
        rx = _start([str(HERE / "ros_echo.py"), mode])
    else:
        args = ["-m", "sensorless_speed_ros.nodes.speed_estimator", "--ros-args"]
        if receiver == IDENTIFYING:
            # online identification in its worker process, a fit every second of the
            # last three (issue 37: the estimate must not wait for it)
            for p in ("identify.online:=true", "identify.window:=3.0", "identify.period:=1.0"):
                args += ["-p", p]
        rx = _start(args)
    rclpy.init(domain_id=int(_env()["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("bench_latency")
    lat: list[float] = []
    node.create_subscription(
        TwistWithCovarianceStamped,
        cv.TOPIC_SPEED,
        lambda m: lat.append((time.time_ns() - cv.stamp_ns(m.header.stamp)) / 1e6),
        data_qos(1000),
    )
    end = time.monotonic() + 30  # the receiver's publisher seen: its first messages count
    while node.count_publishers(cv.TOPIC_SPEED) < 1 and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    args = [mode, str(rate), str(seconds)] + ([str(batch)] if mode == "batches" else [])
    pub = _start([str(HERE / "ros_pub.py"), *args, "--wall-stamps"])
    while pub.poll() is None:
        rclpy.spin_once(node, timeout_sec=0.01)
    _finish(pub)
    end = time.monotonic() + 2
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
    node.destroy_node()
    rclpy.shutdown()
    _stop(rx)
    return np.array(lat[len(lat) // 10 :])  # skip the start-up


#: speed_estimator with ``identify.online`` (a receiver of the latency benchmark)
IDENTIFYING = "speed_estimator, identify.online"

#: (label, mode, rate [samples/s], batch) of the latency benchmark
LATENCY_CASES = [
    ("1 kHz pairs", "pairs", 1000, 1),
    ("5 kHz pairs", "pairs", 5000, 1),
    ("20 kHz, batches of 20", "batches", 20000, 20),
]


def latency_table(repeats: int = 2) -> list[str]:
    """p50/p99 of speed_estimator against the echo node, runs interleaved."""
    lines = [
        "| input | echo p50 [ms] | estimator p50 [ms] | ratio | echo p99 [ms] "
        "| estimator p99 [ms] | ratio | messages (echo/estimator) "
        "| identifying online: p50, p99 [ms], ratio to the estimator's |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for label, mode, rate, batch in LATENCY_CASES:
        got: dict[str, list[np.ndarray]] = {"echo": [], "speed_estimator": [], IDENTIFYING: []}
        for _ in range(repeats):  # interleaved: the machine's load hits all alike
            for rx in got:
                got[rx].append(latency(rx, mode, rate, batch))
        e, s, i = (np.concatenate(got[k]) for k in ("echo", "speed_estimator", IDENTIFYING))
        e50, e99 = np.percentile(e, [50, 99])
        s50, s99 = np.percentile(s, [50, 99])
        i50, i99 = np.percentile(i, [50, 99])
        lines.append(
            f"| {label} | {e50:.2f} | {s50:.2f} | {s50 / e50:.2f} | {e99:.2f} | {s99:.2f} "
            f"| {s99 / e99:.2f} | {e.shape[0]}/{s.shape[0]} "
            f"| {i50:.2f}, {i99:.2f}: {i50 / s50:.2f}, {i99 / s99:.2f} |"
        )
        print(f"  latency {label}: {lines[-1]}", file=sys.stderr, flush=True)
    return lines


def main() -> list[str]:
    raw, raw_log = ceiling(raw_pairs, PAIR_RATES)

    def estimator_pairs(r):
        return estimator_run("pairs", r)

    def estimator_batches(r):
        return estimator_run("batches", r, ["1000"])

    est, est_log = ceiling(estimator_pairs, PAIR_RATES)
    bat, bat_log = ceiling(estimator_batches, BATCH_RATES)
    lat = latency_table()
    lines = [
        "### ROS: subscription ceiling, estimator throughput and latency (one run)",
        "",
        f"Each rate runs {SECONDS:g} s; zero loss = every sent sample counted by the receiver.",
        "",
        "| receiver | input | highest zero-loss rate tried | next rate: received/sent |",
        "|---|---|---|---|",
    ]
    for name, best, log, unit in (
        ("raw rclpy subscriber", raw, raw_log, "pairs/s"),
        ("speed_estimator", est, est_log, "pairs/s"),
        ("speed_estimator", bat, bat_log, "samples/s"),
    ):
        nxt = next((f"{g}/{s}" for r, s, g in log if g != s), "none lost up to the last rate")
        kind = "per-sample pairs" if unit == "pairs/s" else "batches of 1000"
        lines.append(f"| {name} | {kind} | {best} {unit} | {nxt} |")
    ratio = est / raw if raw else float("nan")
    lines += [
        "",
        f"speed_estimator / raw ceiling (pairs): {ratio:.0%}.",
        "",
        "Latency, stamp (wall clock) to estimator/speed arrival at a separate subscriber, "
        "against a minimal rclpy echo node (ros_echo.py) fed by the same publisher; "
        "runs interleaved, two of each; targets p50 <= 1.2x, p99 <= 1.5x echo:",
        "",
        *lat,
    ]
    return lines


if __name__ == "__main__":
    print("\n".join(main()))
