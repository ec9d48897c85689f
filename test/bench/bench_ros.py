"""ROS benchmarks: subscription ceiling, estimator throughput, latency (same run).

- raw ceiling: the highest pair rate that one plain rclpy subscriber (separate
  process, SingleThreadedExecutor) receives without loss;
- speed_estimator: the highest pair rate it takes with zero lost pairs, and
  the batched topic's highest zero-loss sample rate;
- latency: stamp (wall clock) to estimator/speed arrival at 1 kHz per-sample
  input, p50 and p99.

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


def latency(rate: int = 1000, seconds: float = 10.0) -> tuple[float, float, int]:
    import rclpy
    from geometry_msgs.msg import TwistWithCovarianceStamped
    from sensorless_speed_ros.nodes.common import data_qos

    from sensorless_speed_ros import convert as cv

    est = _start(["-m", "sensorless_speed_ros.nodes.speed_estimator", "--ros-args"])
    rclpy.init(domain_id=int(_env()["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("bench_latency")
    lat: list[float] = []
    node.create_subscription(
        TwistWithCovarianceStamped,
        cv.TOPIC_SPEED,
        lambda m: lat.append((time.time_ns() - cv.stamp_ns(m.header.stamp)) / 1e6),
        data_qos(1000),
    )
    time.sleep(1.0)
    pub = _start([str(HERE / "ros_pub.py"), "pairs", str(rate), str(seconds), "--wall-stamps"])
    while pub.poll() is None:
        rclpy.spin_once(node, timeout_sec=0.01)
    _finish(pub)
    end = time.monotonic() + 2
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
    node.destroy_node()
    rclpy.shutdown()
    _stop(est)
    a = np.array(lat[len(lat) // 10 :])  # skip the start-up
    return float(np.percentile(a, 50)), float(np.percentile(a, 99)), a.shape[0]


def main() -> list[str]:
    raw, raw_log = ceiling(raw_pairs, PAIR_RATES)

    def estimator_pairs(r):
        return estimator_run("pairs", r)

    def estimator_batches(r):
        return estimator_run("batches", r, ["1000"])

    est, est_log = ceiling(estimator_pairs, PAIR_RATES)
    bat, bat_log = ceiling(estimator_batches, BATCH_RATES)
    p50, p99, n = latency()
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
        f"Latency at 1 kHz per-sample input, stamp to estimator/speed arrival "
        f"({n} messages): p50 {p50:.2f} ms, p99 {p99:.2f} ms.",
    ]
    return lines


if __name__ == "__main__":
    print("\n".join(main()))
