"""A separate process that publishes phase currents only (no voltage), as some drives do.

    python current_pub.py SECONDS

1 kHz, frame_id "stator_abc": a 5 A balanced set at 60 rad/s electrical (20 rad/s
at n_p = 3) plus a zero-sequence part of 0.05 A. Waits for a subscriber, prints
"ready" and, at the end, "sent N".
"""

from __future__ import annotations

import math
import sys
import time

import rclpy
from geometry_msgs.msg import Vector3Stamped
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy


def main() -> int:
    seconds = float(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node("current_pub")
    qos = QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE
    )
    pub = node.create_publisher(Vector3Stamped, "motor/current_ab", qos)
    end = time.monotonic() + 30.0
    while pub.get_subscription_count() < 1:
        if time.monotonic() > end:
            return 1
        time.sleep(0.01)
    print("ready", flush=True)
    n = int(seconds * 1000)
    start = time.monotonic()
    for k in range(n):
        th = 60.0 * k * 1e-3
        m = Vector3Stamped()
        ns = 10**12 + k * 1_000_000
        m.header.stamp.sec, m.header.stamp.nanosec = ns // 10**9, ns % 10**9
        m.header.frame_id = "stator_abc"
        m.vector.x, m.vector.y, m.vector.z = (
            5.0 * math.cos(th - p * 2.0 * math.pi / 3.0) + 0.05 for p in range(3)
        )
        pub.publish(m)
        ahead = start + (k + 1) * 1e-3 - time.monotonic()
        if ahead > 0.002:
            time.sleep(ahead)
    pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5.0))
    print(f"sent {n}", flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
