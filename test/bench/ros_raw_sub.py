"""Raw subscription ceiling: one rclpy subscriber counting current/voltage messages.

Exits after 3 s without messages and prints the number of complete pairs
(both halves received), the yardstick of the speed_estimator benchmark.
"""

from __future__ import annotations

import sys
import time

import rclpy
from geometry_msgs.msg import Vector3Stamped
from rclpy.executors import SingleThreadedExecutor
from sensorless_speed_ros.nodes.common import data_qos

from sensorless_speed_ros import convert as cv


def main() -> int:
    rclpy.init()
    node = rclpy.create_node("bench_raw_sub")
    seen = {"i": set(), "v": set()}
    last = [time.monotonic()]

    def cb(key):
        def f(msg):
            seen[key].add(cv.stamp_ns(msg.header.stamp))
            last[0] = time.monotonic()

        return f

    node.create_subscription(Vector3Stamped, cv.TOPIC_CURRENT, cb("i"), data_qos(1000))
    node.create_subscription(Vector3Stamped, cv.TOPIC_VOLTAGE, cb("v"), data_qos(1000))
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    started = False
    while True:
        ex.spin_once(timeout_sec=0.1)
        if seen["i"]:
            started = True
        if started and time.monotonic() - last[0] > 3.0:
            break
    print(f"pairs {len(seen['i'] & seen['v'])}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
