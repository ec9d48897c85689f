"""encoder_guard: the drive's encoder checked against the virtual encoder, and the estimate
in its place, live and without a jump, while the encoder fails.

Subscribes ``encoder/joint_state`` (the drive's encoder, sensor_msgs/JointState: the
joint ``encoder_joint``, or the only one) and ``estimator/joint_state`` (speed_estimator's
virtual encoder: with ``flux_pll`` or ``hybrid`` the rotor's angle). Publishes ``joint_states``
(sensor_msgs/JointState, joint ``joint_name``: the position and velocity of the source
in use, the encoder's while it is plausible, else the estimate's, offset-corrected,
continuous and carried to the encoder's stamp) at each encoder message (at each
estimate while the encoder is silent), and ``diagnostics`` (``source``,
``fault``, the residuals, the limit in force, since when, ``switches``, the messages and
the bad ones counted). A WARN line at each switch to the estimate, an INFO line at the
fail-back. The logic, thresholds and fault classes: :mod:`sensorless_speed.guard`.

Time: the stamps of the messages (simulation time or the drive's clock) for the
residuals; an encoder from which no message arrived for ``timeout`` seconds of the
node's steady clock has dropped out (the two topics' messages need not arrive in stamp
order: a drive, or motor_sim faster than real time, sends them in bursts). A message
without a usable position (empty, NaN, no such joint) is counted and skipped; a NaN
position from the drive's encoder for ``timeout`` seconds is a disconnect.

Parameters: ``n_p`` (0: ``motor.n_p`` of the params file's motor section), ``joint_name``,
``encoder_joint``, ``angle_limit`` [rad electrical], ``speed_limit`` [-], ``timeout`` [s],
``hold`` [s], ``diagnostics_period`` [s], ``validated`` (true: each encoder reading is
published once an estimate after it was judged, so a failing encoder's readings are
never published and the switch makes no step, at the cost of one estimate period of
latency; false: at once); every ``motor.*`` key is accepted, so the speed_estimator
section's motor can be copied as it is.
"""

from __future__ import annotations

import math
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import JointState
from sensorless_speed.guard import EncoderGuard, GuardConfig
from sensorless_speed.params import ParameterError

from .. import convert as cv
from .common import (
    OK,
    WARN,
    SuiteNode,
    data_qos,
    diagnostic_array,
    flag,
    input_qos,
    number,
    run,
)

DEFAULTS: dict[str, Any] = {
    "n_p": 0,
    "motor.n_p": 3,
    "joint_name": "rotor",
    "encoder_joint": "",
    "angle_limit": GuardConfig.__dataclass_fields__["angle_limit"].default,
    "speed_limit": GuardConfig.__dataclass_fields__["speed_limit"].default,
    "timeout": GuardConfig.__dataclass_fields__["timeout"].default,
    "hold": GuardConfig.__dataclass_fields__["hold"].default,
    "diagnostics_period": 1.0,
    "qos_depth": 100,
    "validated": True,
}


def build(tree: dict[str, Any]) -> dict[str, Any]:
    """Validate the parameters; the guard's config and the node's settings."""
    n_p = number(tree, "n_p", int, 0)
    if n_p == 0:
        n_p = number(tree.get("motor") or {}, "n_p", int, 1)
    cfg = GuardConfig(
        n_p=n_p,
        angle_limit=number(tree, "angle_limit", float, 0, True),
        speed_limit=number(tree, "speed_limit", float, 0, True),
        timeout=number(tree, "timeout", float, 0, True),
        hold=number(tree, "hold", float, 0),
    )
    for key in ("joint_name", "encoder_joint"):
        if not isinstance(tree.get(key), str):
            raise ParameterError(f"{key} must be a string, got {tree.get(key)!r}")
    if not tree["joint_name"]:
        raise ParameterError("joint_name must not be empty")
    return {
        "guard": cfg,
        "joint_name": tree["joint_name"],
        "encoder_joint": tree["encoder_joint"],
        "diagnostics_period": number(tree, "diagnostics_period", float, 0, True),
        "qos_depth": number(tree, "qos_depth", int, 1),
        "validated": flag(tree, "validated"),
    }


def _joint_value(msg: JointState, name: str, field: str) -> float | None:
    """The value of joint ``name`` (or of the only joint, for "") in ``msg.field``."""
    values = getattr(msg, field)
    names = list(msg.name)
    if name:
        if name not in names:
            return None
        k = names.index(name)
    elif len(values) == 1 or len(names) <= 1:
        k = 0
    else:
        return None
    if k >= len(values):
        return None
    return float(values[k])


class EncoderGuardNode(SuiteNode):
    """See the module docstring."""

    def __init__(self, **kwargs: Any):
        super().__init__("encoder_guard", DEFAULTS, open_prefixes=("motor.",), **kwargs)
        cfg = build(self.param_tree())
        self.cfg = cfg
        self.guard = EncoderGuard(cfg["guard"])
        self.n_p = cfg["guard"].n_p
        self.pub = self.create_publisher(
            JointState, cv.TOPIC_JOINT_STATES, data_qos(cfg["qos_depth"])
        )
        self.pub_diag = self.create_publisher(DiagnosticArray, cv.TOPIC_DIAGNOSTICS, 10)
        qos = input_qos(0)
        self.create_subscription(JointState, cv.TOPIC_ENCODER, self._on_encoder, qos)
        self.create_subscription(JointState, cv.TOPIC_JOINT_ESTIMATE, self._on_estimate, qos)
        self.counts = {"encoder": 0, "estimate": 0, "bad_encoder": 0, "bad_estimate": 0}
        self._last_stamp: float | None = None
        #: joint_states published, by source
        self.published = {"encoder": 0, "estimate": 0}
        self._last_estimate_stamp = None
        self._encoder_arrival: float | None = None
        self._source = self.guard.source
        self._fault = self.guard.fault
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(cfg["diagnostics_period"], self._diagnostics, clock=steady)
        self.create_timer(min(cfg["guard"].timeout / 4, 0.01), self._check_dropout, clock=steady)
        self.get_logger().info(
            f"guarding {cv.TOPIC_ENCODER} with {cv.TOPIC_JOINT_ESTIMATE} (n_p {self.n_p}, "
            f"angle limit {cfg['guard'].angle_limit:g} rad electrical)"
        )

    # -- inputs ---------------------------------------------------------------------
    def _on_encoder(self, msg: JointState) -> None:
        t = cv.stamp_ns(msg.header.stamp) / 1e9
        pos = _joint_value(msg, self.cfg["encoder_joint"], "position")
        if pos is None:  # no such joint, or no position at all
            self.counts["bad_encoder"] += 1
            return
        vel = _joint_value(msg, self.cfg["encoder_joint"], "velocity")
        if vel is not None and not math.isfinite(vel):
            vel = None
        self.counts["encoder"] += 1
        self._encoder_arrival = time.monotonic()
        if not math.isfinite(pos):
            self.counts["bad_encoder"] += 1  # a disconnected encoder: judged by the guard
        self.guard.encoder(t, pos, vel)
        self._after(t, "encoder", msg.header.stamp)

    def _on_estimate(self, msg: JointState) -> None:
        t = cv.stamp_ns(msg.header.stamp) / 1e9
        omega = _joint_value(msg, "", "velocity")
        if omega is None or not math.isfinite(omega):
            self.counts["bad_estimate"] += 1
            return
        pos = _joint_value(msg, "", "position")
        angle = None if pos is None or not math.isfinite(pos) else self.n_p * pos
        self.counts["estimate"] += 1
        self.guard.estimate(t, angle, omega)
        self._after(t, "estimate", msg.header.stamp)
        self._last_estimate_stamp = msg.header.stamp

    def _check_dropout(self) -> None:
        since = self._encoder_arrival
        if since is None or self._last_stamp is None:
            return
        if time.monotonic() - since >= self.cfg["guard"].timeout:
            self.guard.dropout(self._last_stamp)
            if self._last_estimate_stamp is not None:
                self._after(self._last_stamp, "", self._last_estimate_stamp)

    def _after(self, t: float, came: str, stamp) -> None:
        g = self.guard
        if g.source == self._source == "estimate" and g.fault != self._fault and g.fault:
            self.get_logger().warning(
                f"encoder fault '{g.fault}' at t = {t:.4f} s (still on the estimate)"
            )
        self._fault = g.fault
        if g.source != self._source:
            if g.source == "estimate":
                self.get_logger().warning(
                    f"encoder fault '{g.fault}' at t = {t:.4f} s (angle residual "
                    f"{g.angle_residual:.3f} rad electrical, limit {g.angle_limit:.3f}): "
                    "joint_states now from the estimate"
                )
            else:
                self.get_logger().info(
                    f"encoder healthy for {self.cfg['guard'].hold:g} s: joint_states from the "
                    "encoder again"
                )
            self._source = g.source
        # published at the encoder's rate (its stamps, whichever source is in use): with
        # ``validated`` each reading once an estimate after it was judged (no step at a
        # switch, an estimate period later), else at once; at the estimate's while the
        # encoder is silent or sends no position
        silent = g.fault in ("dropout", "disconnect")
        if self.cfg["validated"]:
            out = g.released()
            if came == "estimate" and g.source == "estimate" and silent:
                out.append((t, g.position_at(t), g.velocity))
        elif came == "encoder" or (came == "estimate" and g.source == "estimate" and silent):
            out = [(t, g.position_at(t), g.velocity)]
        else:
            out = []
        for t_out, pos, vel in out:
            if not math.isfinite(pos):
                continue
            js = JointState()
            js.header.stamp = cv.time_msg(round(t_out * 1e9))
            js.name = [self.cfg["joint_name"]]
            js.position = [pos]
            js.velocity = [vel if math.isfinite(vel) else 0.0]
            self.pub.publish(js)
            self.published[came or "estimate"] += 1
        self._last_stamp = t

    # -- diagnostics ----------------------------------------------------------------------
    def _diagnostics(self) -> None:
        g = self.guard
        level = OK if g.source == "encoder" else WARN
        text = "encoder in use" if level == OK else f"estimate in use: encoder fault {g.fault}"
        values = {
            "source": g.source,
            "fault": g.fault or "none",
            "angle_residual": g.angle_residual,
            "speed_residual": g.speed_residual,
            "angle_limit": g.angle_limit,
            "since": g.since,
            "switches": g.switches,
            **{f"messages_{k}": v for k, v in self.counts.items()},
            **{f"published_{k}": v for k, v in self.published.items()},
        }
        self.pub_diag.publish(diagnostic_array(self, "guard", level, text, values))

    def finish(self) -> None:
        self._diagnostics()


def main(args: list[str] | None = None) -> int:
    return run(EncoderGuardNode, "encoder_guard", args)


if __name__ == "__main__":
    raise SystemExit(main())
