"""A separate process that publishes a clean 1 kHz pair stream with hostile messages mixed in.

    python hostile_pub.py SECONDS SEED

omega = 20 rad/s at n_p = 3: the current (5 A) and the voltage (24 V) rotate at
60 rad/s. Mixed in, at random pairs: 5 % bad floats (NaN, inf, 1e308, 1e13,
zeros, subnormals), 2 % corrupted stamps (sec = 0, sec = 2^31 - 1, duplicates
of the previous stamp), 1 % oversized frame ids (16 kB), and malformed batches
on motor/samples_ab at 2 % of the pair rate. Waits until the estimator's
subscriptions match (prints "ready"), paces itself at 1 kHz, and prints one
JSON line with what it sent, so the test knows what to expect.
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np
import rclpy
from geometry_msgs.msg import Vector3Stamped
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

BAD = [math.nan, math.inf, -math.inf, 1e308, 1e13, 0.0, 5e-324]


def vec(ns: int, x: float, y: float, frame: str = "stator_ab") -> Vector3Stamped:
    m = Vector3Stamped()
    m.header.stamp.sec = ns // 1_000_000_000
    m.header.stamp.nanosec = ns % 1_000_000_000
    m.header.frame_id = frame
    m.vector.x, m.vector.y = float(x), float(y)
    return m


def malformed(rng) -> Float64MultiArray:
    m = Float64MultiArray()
    kind = int(rng.integers(0, 3))
    if kind == 0:  # the layout promises more than the data holds
        m.layout.dim = [
            MultiArrayDimension(label="sample", size=10, stride=50),
            MultiArrayDimension(label="channel", size=5, stride=5),
        ]
        m.data = [1.0] * 7
    elif kind == 1:  # wrong channel count
        m.layout.dim = [
            MultiArrayDimension(label="sample", size=2, stride=6),
            MultiArrayDimension(label="channel", size=3, stride=3),
        ]
        m.data = [0.0] * 6
    else:  # no layout at all
        m.data = [1.0, 2.0, 3.0]
    return m


def main() -> int:
    seconds, seed = float(sys.argv[1]), int(sys.argv[2])
    rng = np.random.default_rng(seed)
    rclpy.init()
    node = rclpy.create_node("hostile_pub")
    qos = QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE
    )
    pi = node.create_publisher(Vector3Stamped, "motor/current_ab", qos)
    pv = node.create_publisher(Vector3Stamped, "motor/voltage_ab", qos)
    pb = node.create_publisher(Float64MultiArray, "motor/samples_ab", qos)
    end = time.monotonic() + 30.0
    while min(p.get_subscription_count() for p in (pi, pv, pb)) < 1:
        if time.monotonic() > end:
            print("no subscriber", flush=True)
            return 1
        time.sleep(0.01)
    print("ready", flush=True)
    n = int(seconds * 1000)
    sent = {
        "pairs": n,
        "bad_float": 0,
        "stamp_jump": 0,
        "stamp_duplicate": 0,
        "stamp_duplicate_of_rejected": 0,
        "big_frame": 0,
        "malformed": 0,
    }
    t0_ns = 1_700_000_000 * 10**9  # a drive's wall clock
    last_ns = None
    last_kind = None  # kind of the pair whose stamp a duplicate repeats
    start = time.monotonic()
    prev_kind = None
    for k in range(n):
        ns = t0_ns + k * 1_000_000
        th = 60.0 * k * 1e-3
        i = [5.0 * math.cos(th), 5.0 * math.sin(th)]
        v = [-24.0 * math.sin(th), 24.0 * math.cos(th)]
        frame = "stator_ab"
        u = rng.random()
        kind = None
        if 0 < k and u < 0.02 and prev_kind is None:  # isolated corrupted stamps
            c = int(rng.integers(0, 3))
            if c == 0:
                ns, kind = 0, "stamp_jump"
            elif c == 1:
                ns, kind = (2**31 - 1) * 10**9, "stamp_jump"
            else:
                # a duplicate of a rejected sample is the first valid one with that stamp
                ns = last_ns
                kind = (
                    "stamp_duplicate_of_rejected" if last_kind == "bad_float" else "stamp_duplicate"
                )
        elif u < 0.07:
            kind = "bad_float"
            target = i if rng.random() < 0.5 else v
            target[int(rng.integers(0, 2))] = BAD[int(rng.integers(0, len(BAD)))]
        elif u < 0.08:
            kind, frame = "big_frame", "stator_ab" + "x" * 16384
        if kind:
            sent[kind] += 1
        prev_kind = kind if kind and kind.startswith("stamp") else None
        pi.publish(vec(ns, *i, frame))
        pv.publish(vec(ns, *v, frame))
        if not (kind and kind.startswith("stamp")):
            last_ns, last_kind = ns, kind
        if rng.random() < 0.02:
            pb.publish(malformed(rng))
            sent["malformed"] += 1
        # pace at 1 kHz (sleep in coarse steps: the scheduler's granularity)
        ahead = start + (k + 1) * 1e-3 - time.monotonic()
        if ahead > 0.002:
            time.sleep(ahead)
    for p in (pi, pv, pb):
        p.wait_for_all_acked(rclpy.duration.Duration(seconds=5.0))
    print(json.dumps(sent), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
