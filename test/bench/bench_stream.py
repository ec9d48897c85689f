"""Peak memory and time of speed_validate on long bags of batches (5 M and 50 M samples).

The bags are generated here (not shipped): 20 kHz samples in batches of 1000
(motor/samples_ab), and per-sample pairs (motor/current_ab + voltage_ab) for
the pairing path, with the truth at 1 kHz (motor/joint_state), a steady
operating point of the Table 1 motor with the paper's assumption exact
(test/synthetic.py), so the estimates have something to converge to. Messages
are written from serialized templates whose stamp and data bytes are patched
with numpy (writing 50 M samples through rclpy would take minutes).

Each speed_validate run is its own process; its peak RSS (VmHWM in
/proc/self/status) is read by the process itself at exit. The largest bag also
runs without the compiled kernel (SENSORLESS_KERNEL=numpy: numba not imported).
In the same run, for the 5 M bag: the bag's raw messages off the file (rosbags,
no decoding) against the streaming read alone (decode + pairing, no
estimation), and the in-memory read (read_samples) with its RSS for contrast.

    python test/bench/bench_stream.py [--sizes 5e6 50e6] [--pairs 2e6]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

RATE = 20_000.0
BATCH = 1000
TRUTH_EVERY = 20  # samples per truth message: 1 kHz


def write_pairs_bag(path: Path, n: int) -> float:
    """A bag of n per-sample pairs (and the truth at 1 kHz); returns the seconds it took."""
    from rclpy.serialization import serialize_message
    from sensorless_speed.params import MotorParams
    from synthetic import aligned_signals

    from sensorless_speed_ros import bag as bg
    from sensorless_speed_ros import convert as cv

    t0 = time.perf_counter()
    w = bg.open_writer(path)
    ci = bg.add_topic(w, cv.TOPIC_CURRENT, bg.SUITE_TOPICS[cv.TOPIC_CURRENT])
    cvv = bg.add_topic(w, cv.TOPIC_VOLTAGE, bg.SUITE_TOPICS[cv.TOPIC_VOLTAGE])
    ct = bg.add_topic(w, cv.TOPIC_TRUTH, bg.SUITE_TOPICS[cv.TOPIC_TRUTH])
    tmpl = bytearray(serialize_message(cv.vector3_stamped(0, 0.0, 0.0)))
    tmpl_t = bytearray(serialize_message(cv.joint_state_msg(0, 1.5, 2.5, 3.5)))
    vel_at = bytes(tmpl_t).index(np.float64(2.5).tobytes())
    omega = 20.0
    for a in range(0, n, 100_000):
        k = np.arange(a, min(a + 100_000, n))
        t = k / RATE
        i_ab, v_ab = aligned_signals(MotorParams(), omega, 2.0, t)
        ns = np.rint(t * 1e9).astype(np.int64)
        stamps = np.column_stack((ns // 10**9, ns % 10**9)).astype("<u4")
        for j in range(k.shape[0]):
            stamp = stamps[j].tobytes()
            for conn, xy in ((ci, i_ab[j]), (cvv, v_ab[j])):
                tmpl[4:12] = stamp
                tmpl[-24:-8] = xy.tobytes()
                w.write(conn, int(ns[j]), bytes(tmpl))
            if k[j] % TRUTH_EVERY == 0:
                tmpl_t[4:12] = stamp
                tmpl_t[vel_at : vel_at + 8] = np.float64(omega).tobytes()
                w.write(ct, int(ns[j]), bytes(tmpl_t))
    w.close()
    return time.perf_counter() - t0


def write_bag(path: Path, n: int) -> float:
    """A bag of n samples in batches; returns the seconds it took."""
    from rclpy.serialization import serialize_message
    from sensorless_speed.params import MotorParams
    from synthetic import aligned_signals

    from sensorless_speed_ros import bag as bg
    from sensorless_speed_ros import convert as cv

    t0 = time.perf_counter()
    motor = MotorParams()
    w = bg.open_writer(path)
    cb = bg.add_topic(w, cv.TOPIC_SAMPLES, bg.SUITE_TOPICS[cv.TOPIC_SAMPLES])
    ct = bg.add_topic(w, cv.TOPIC_TRUTH, bg.SUITE_TOPICS[cv.TOPIC_TRUTH])
    zeros = np.zeros((BATCH, 2))
    tmpl_b = bytearray(serialize_message(cv.samples_msg(np.zeros(BATCH), zeros, zeros)))
    data_at = len(tmpl_b) - 8 * 5 * BATCH
    tmpl_t = bytearray(serialize_message(cv.joint_state_msg(0, 1.5, 2.5, 3.5)))
    vel_at = bytes(tmpl_t).index(np.float64(2.5).tobytes())  # velocity[0]
    omega = 20.0
    step = 1.0 / RATE
    for a in range(0, n, BATCH):
        m = min(BATCH, n - a)
        k = np.arange(a, a + m)
        t = k * step
        i_ab, v_ab = aligned_signals(motor, omega, 2.0, t)
        ns = np.rint(t * 1e9).astype(np.int64)
        rows = np.column_stack((ns / 1e9, i_ab, v_ab))
        if m == BATCH:
            msg = tmpl_b
            msg[data_at:] = rows.tobytes()
        else:
            msg = bytearray(serialize_message(cv.samples_msg(rows[:, 0], i_ab, v_ab)))
        w.write(cb, int(ns[0]), bytes(msg))
        for j in range(0, m, TRUTH_EVERY):
            tm = tmpl_t
            tm[4:12] = np.array([ns[j] // 10**9, ns[j] % 10**9], "<u4").tobytes()
            tm[vel_at : vel_at + 8] = np.float64(omega).tobytes()
            w.write(ct, int(ns[j]), bytes(tm))
    w.close()
    return time.perf_counter() - t0


CHILD = r"""
import json, sys, time
mode, bag = sys.argv[1], sys.argv[2]
from rosbags.rosbag2 import Reader
from sensorless_speed_ros.bag import read_samples, stream_samples
from sensorless_speed_ros.cli import speed_validate
t0 = time.perf_counter()  # imports done: the time of the work itself
code = 0
if mode == "validate":
    code = speed_validate.main([bag, "--method", *sys.argv[3:]])
elif mode == "stream-read":
    s = stream_samples(bag)
    n = sum(item[1].shape[0] for item in s.items() if item[0] == "samples")
    s.close()
elif mode == "memory-read":
    n = read_samples(bag).ns.shape[0]
elif mode == "raw":
    with Reader(bag) as rd:
        sum(len(raw) for _c, _t, raw in rd.messages())
# VmHWM: this process's own peak (ru_maxrss would keep the parent's size at fork)
with open("/proc/self/status") as f:
    rss = next(int(ln.split()[1]) for ln in f if ln.startswith("VmHWM")) / 1024
print(json.dumps({"code": code, "rss_mb": rss, "s": time.perf_counter() - t0}), file=sys.stderr)
"""


def child(mode: str, bag: Path, *args: str, env: dict | None = None) -> dict:
    p = subprocess.run(
        [sys.executable, "-c", CHILD, mode, str(bag), *args],
        capture_output=True,
        text=True,
        check=False,
        env=None if env is None else {**os.environ, **env},
    )
    last = p.stderr.strip().splitlines()[-1]
    out = json.loads(last)
    if out["code"] != 0:
        raise RuntimeError(p.stderr[-2000:])
    out["table"] = p.stdout
    return out


def main(sizes=(5_000_000, 50_000_000), pairs=(2_000_000,)) -> list[str]:
    lines = [
        "### speed_validate on long bags of batches (20 kHz, 1000 samples a message, "
        "truth at 1 kHz)",
        "",
        "| samples | bag [MB] | methods | speed_validate [s] | peak RSS [MB] |",
        "|---|---|---|---|---|",
    ]
    read_lines = []
    with tempfile.TemporaryDirectory() as d:
        for n in sizes:
            bag = Path(d) / f"b{n}"
            gen_s = write_bag(bag, int(n))
            mb = sum(f.stat().st_size for f in bag.iterdir()) / 2**20
            print(f"  wrote {n:.0f} samples ({mb:.0f} MB) in {gen_s:.0f} s", file=sys.stderr)
            runs = [(["paper"], None), (["paper", "frequency"], None)]
            if n == sizes[-1]:  # and without the compiled kernel (numba not imported)
                runs.append((["paper"], {"SENSORLESS_KERNEL": "numpy"}))
            for methods, env in runs:
                r = child("validate", bag, *methods, env=env)
                label = " + ".join(methods) + (", numpy path" if env else "")
                lines.append(
                    f"| {n / 1e6:g} M | {mb:.0f} | {label} | {r['s']:.1f} | {r['rss_mb']:.0f} |"
                )
                print(f"  {lines[-1]}", file=sys.stderr, flush=True)
            if n == sizes[0]:
                raw, stream = child("raw", bag), child("stream-read", bag)
                mem = child("memory-read", bag)
                read_lines = [
                    "",
                    f"Reading the {n / 1e6:g} M-sample bag (same run, each its own process):",
                    "",
                    "| read | time [s] | / raw | peak RSS [MB] |",
                    "|---|---|---|---|",
                    f"| raw messages (rosbags, no decoding) | {raw['s']:.2f} | 1.0x "
                    f"| {raw['rss_mb']:.0f} |",
                    f"| stream_samples (chunks) | {stream['s']:.2f} "
                    f"| {stream['s'] / raw['s']:.1f}x | {stream['rss_mb']:.0f} |",
                    f"| read_samples (whole bag in memory) | {mem['s']:.2f} "
                    f"| {mem['s'] / raw['s']:.1f}x | {mem['rss_mb']:.0f} |",
                ]
            for f in bag.iterdir():
                f.unlink()
        for n in pairs:
            bag = Path(d) / f"p{n}"
            gen_s = write_pairs_bag(bag, int(n))
            mb = sum(f.stat().st_size for f in bag.iterdir()) / 2**20
            print(f"  wrote {n:.0f} pairs ({mb:.0f} MB) in {gen_s:.0f} s", file=sys.stderr)
            r = child("validate", bag, "paper")
            mem = child("memory-read", bag)
            lines.append(
                f"| {n / 1e6:g} M, per-sample pairs | {mb:.0f} | paper | {r['s']:.1f} "
                f"| {r['rss_mb']:.0f} (whole-bag read_samples alone: {mem['rss_mb']:.0f}) |"
            )
            print(f"  {lines[-1]}", file=sys.stderr, flush=True)
    return lines + read_lines


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", nargs="+", type=float, default=[5e6, 50e6])
    ap.add_argument("--pairs", nargs="*", type=float, default=[2e6])
    a = ap.parse_args()
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    print("\n".join(main(tuple(int(x) for x in a.sizes), tuple(int(x) for x in a.pairs))))
