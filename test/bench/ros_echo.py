"""The latency yardstick: a minimal rclpy node that republishes each input as a speed.

    python ros_echo.py pairs|batches

Subscribes to motor/voltage_ab (pairs) or motor/samples_ab (batches) with the
estimator's QoS and publishes one TwistWithCovarianceStamped on
estimator/speed per message, stamped with the input's stamp (a batch: its last
row's time), as speed_estimator does: the same topics, types and QoS, and
no estimation, spun by rclpy's SingleThreadedExecutor as a minimal node is
(speed_estimator spins the EventsExecutor). Stops on SIGINT.
"""

from __future__ import annotations

import signal
import sys

import rclpy
from geometry_msgs.msg import TwistWithCovarianceStamped, Vector3Stamped
from rclpy.executors import SingleThreadedExecutor
from sensorless_speed_ros.nodes.common import data_qos
from std_msgs.msg import Float64MultiArray

from sensorless_speed_ros import convert as cv


def main() -> int:
    mode = sys.argv[1]
    rclpy.init()
    node = rclpy.create_node("speed_estimator")  # the name the publisher waits for
    pub = node.create_publisher(TwistWithCovarianceStamped, cv.TOPIC_SPEED, data_qos(1000))

    def on_pair(msg: Vector3Stamped) -> None:
        out = TwistWithCovarianceStamped()
        out.header.stamp = msg.header.stamp
        out.twist.twist.angular.z = msg.vector.x
        pub.publish(out)

    def on_batch(msg: Float64MultiArray) -> None:
        out = TwistWithCovarianceStamped()
        out.header.stamp = cv.time_msg(cv.sec_to_ns(msg.data[-5]))
        out.twist.twist.angular.z = msg.data[-4]
        pub.publish(out)

    if mode == "pairs":
        node.create_subscription(Vector3Stamped, cv.TOPIC_VOLTAGE, on_pair, data_qos(1000))
        # the estimator subscribes to the current too: the publisher waits for both
        node.create_subscription(Vector3Stamped, cv.TOPIC_CURRENT, lambda m: None, data_qos(1000))
    else:
        node.create_subscription(Float64MultiArray, cv.TOPIC_SAMPLES, on_batch, data_qos(1000))
    stop = []
    signal.signal(signal.SIGINT, lambda *a: stop.append(1))
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    while not stop:
        ex.spin_once(timeout_sec=0.05)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
