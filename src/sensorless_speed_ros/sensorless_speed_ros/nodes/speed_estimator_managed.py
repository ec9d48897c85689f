"""speed_estimator_managed: speed_estimator as a ROS 2 managed (lifecycle) node.

Node name ``speed_estimator``, the same parameters, topics and diagnostics as
:mod:`.speed_estimator`, started by a lifecycle manager (``ros2 lifecycle set``,
nav2's lifecycle_manager, or the lifecycle_msgs services directly):

- unconfigured: parameters only (a set_parameters is checked, not applied);
- configure: validates the parameters (a bad one fails the transition with the
  reason in the log: the node stays unconfigured) and creates the estimation
  session and the subscriptions; samples are estimated from here on;
- activate: estimator/speed and estimator/regression are published;
- deactivate: publishing stops, the estimate and all counters are kept;
- cleanup: everything configure made is released (back to unconfigured);
- shutdown: released too, and the process ends.

Diagnostics are published from configure on, in every state, so a monitor sees
an inactive estimator too.
"""

from __future__ import annotations

import time
from typing import Any

from rclpy.lifecycle import LifecycleNode, State, TransitionCallbackReturn
from sensorless_speed.params import ParameterError

from .common import SuiteParams, run
from .speed_estimator import DEFAULTS, EstimatorBody, build


class ManagedSpeedEstimatorNode(EstimatorBody, SuiteParams, LifecycleNode):
    """See the module docstring."""

    def __init__(self, **kwargs: Any):
        LifecycleNode.__init__(
            self, "speed_estimator", automatically_declare_parameters_from_overrides=True, **kwargs
        )
        self._declare_suite_parameters("speed_estimator", DEFAULTS)
        self._exit_at: float | None = None
        self.validate_on_set(self._apply)
        self.get_logger().info("managed speed_estimator: unconfigured")

    def on_configure(self, state: State) -> TransitionCallbackReturn:
        try:
            cfg = build(self.param_tree())
        except ParameterError as exc:
            self.get_logger().error(f"configure failed: invalid parameter: {exc}")
            return TransitionCallbackReturn.FAILURE
        self._start_estimating(cfg, self.create_lifecycle_publisher)
        self.get_logger().info("configured (inactive: estimating, not publishing)")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: State) -> TransitionCallbackReturn:
        self.get_logger().info("active: publishing estimator/speed")
        return super().on_activate(state)

    def on_deactivate(self, state: State) -> TransitionCallbackReturn:
        self.get_logger().info("inactive: publishing stopped, estimate kept")
        return super().on_deactivate(state)

    def on_cleanup(self, state: State) -> TransitionCallbackReturn:
        self.finish()
        self._stop_estimating()
        self.get_logger().info("cleaned up: unconfigured")
        return TransitionCallbackReturn.SUCCESS

    @property
    def done(self) -> bool:
        """After shutdown, a second more of spinning: the transition's reply gets out
        (reliable delivery needs its writer alive to resend a lost packet)."""
        return self._exit_at is not None and time.monotonic() >= self._exit_at

    def on_shutdown(self, state: State) -> TransitionCallbackReturn:
        self.finish()
        self._stop_estimating()
        self._exit_at = time.monotonic() + 1.0
        return TransitionCallbackReturn.SUCCESS


def main(args: list[str] | None = None) -> int:
    return run(ManagedSpeedEstimatorNode, "speed_estimator", args)


if __name__ == "__main__":
    raise SystemExit(main())
