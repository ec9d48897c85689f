"""Load generator of the ROS benchmarks: publishes current/voltage pairs or batches.

    python ros_pub.py pairs RATE_HZ SECONDS [--wall-stamps]
    python ros_pub.py batches SAMPLES_PER_S SECONDS BATCH [--wall-stamps]

Waits for one subscriber, publishes at the target rate with sample stamps
(simulation time from 0, or the wall clock), then prints what it sent.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
import rclpy
from geometry_msgs.msg import Vector3Stamped
from rclpy.duration import Duration
from sensorless_speed_ros.nodes.common import data_qos
from std_msgs.msg import Float64MultiArray

from sensorless_speed_ros import convert as cv


def main() -> int:
    mode, rate, seconds = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
    rclpy.init()
    node = rclpy.create_node("bench_pub")
    q = data_qos(1000)
    if mode == "pairs":
        pubs = [
            node.create_publisher(Vector3Stamped, cv.TOPIC_CURRENT, q),
            node.create_publisher(Vector3Stamped, cv.TOPIC_VOLTAGE, q),
        ]
    else:
        pubs = [node.create_publisher(Float64MultiArray, cv.TOPIC_SAMPLES, q)]
    end = time.monotonic() + 20
    while min(p.get_subscription_count() for p in pubs) < 1 and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(1.0)
    wall = "--wall-stamps" in sys.argv
    sent = 0
    t0 = time.monotonic()
    origin = time.time_ns() if wall else 0
    if mode == "pairs":
        n = int(rate * seconds)
        for k in range(n):
            due = t0 + k / rate
            wait = due - time.monotonic()
            if wait > 0:  # sleep, not spin: the machine has two cores to share
                time.sleep(wait)
            ns = time.time_ns() if wall else origin + round(k * 1e9 / rate)
            a = 0.06 * k
            pubs[0].publish(cv.vector3_stamped(ns, 90 * math.cos(a), 90 * math.sin(a)))
            pubs[1].publish(cv.vector3_stamped(ns, 60 * math.cos(a + 0.3), 60 * math.sin(a + 0.3)))
            sent += 1
    else:
        batch = int(sys.argv[4])
        nb = int(rate * seconds / batch)
        for b in range(nb):
            due = t0 + b * batch / rate
            while time.monotonic() < due:
                time.sleep(0.0002)
            k = np.arange(b * batch, (b + 1) * batch)
            if wall:  # the last row is now, the others one sample period apart
                t = time.time_ns() / 1e9 - (batch - 1 - np.arange(batch)) / rate
            else:
                t = k / rate
            a = 0.06 * k
            i = np.column_stack((90 * np.cos(a), 90 * np.sin(a)))
            v = np.column_stack((60 * np.cos(a + 0.3), 60 * np.sin(a + 0.3)))
            pubs[0].publish(cv.samples_msg(t, i, v))
            sent += batch
    elapsed = time.monotonic() - t0
    for p in pubs:
        p.wait_for_all_acked(Duration(seconds=3.0))
    print(f"sent {sent} in {elapsed:.3f} s", flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
