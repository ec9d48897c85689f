"""motor_sim: the PMSM (4)-(6) under the paper's open-loop drive (37)-(40) or FOC.

drive.mode (auto: the scenario's drive) selects the paper's open-loop voltage
drive or sensored field-oriented control with a ZOH or PWM converter
(:mod:`sensorless_speed.foc`, :mod:`sensorless_speed.inverter`); under FOC the
published current is the one sampled at each control instant and the voltage
the controller's voltage for the period that starts there, as a drive knows
them. Salient motors take motor.L_d and motor.L_q.

Publishes motor/current_ab + motor/voltage_ab (one pair per sample, same
stamp) or motor/samples_ab (batch_size > 1), the truth on motor/joint_state,
/clock (publish_clock) and diagnostics. Sample stamps are simulation time,
from zero (time_origin "zero") or from the wall clock at start ("now").

Start: the first sample waits until ``wait_for_subscribers`` readers (true: one,
an integer: that many, false: none) are matched and have acknowledged it,
at every real_time_factor, so that nothing is published into the void.

Pacing: real_time_factor 1 follows the wall clock, N runs N times faster, 0
runs as fast as the simulation computes (about 30x real time at 1 kHz). Samples
are never skipped: when generation cannot keep up the simulation runs slower
instead. Delivery is reliable (KEEP_LAST qos_depth): a subscriber that falls
more than qos_depth messages behind loses the oldest, so use batches
(batch_size > 1) for fast runs; the estimator counts what does not pair.
"""

from __future__ import annotations

import math
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock as ClockMsg
from sensorless_speed.encoder_model import EncoderModel, SimulatedEncoder
from sensorless_speed.params import DriveParams, MotorParams, ParameterError, field_defaults
from sensorless_speed.scenarios import scenario_from_mapping
from sensorless_speed.simulate import drive_mode, make_simulator

from .. import convert as cv
from .common import (
    OK,
    WARN,
    SubscriberGate,
    SuiteNode,
    data_qos,
    diagnostic_array,
    flag,
    number,
    run,
    subscriber_wait,
)

DEFAULTS: dict[str, Any] = {
    **{f"motor.{k}": v for k, v in field_defaults(MotorParams).items()},
    **{f"drive.{k}": v for k, v in field_defaults(DriveParams).items()},
    "scenario.name": "paper_step",
    "noise.power": -1.0,
    "seed": 0,
    "sample_rate": 1000.0,
    "batch_size": 1,
    "real_time_factor": 1.0,
    "publish_clock": False,
    "time_origin": "zero",
    "max_step": 2.5e-4,
    "qos_depth": 1000,
    "truth_every": 10,
    "wait_for_subscribers": True,
    "encoder.counts": 4096,
    "encoder.rate": 0.0,
    "encoder.latency": 0.0,
    "encoder.fault": "none",
    "encoder.fault_at": 0.0,
}


def build(tree: dict[str, Any]) -> dict[str, Any]:
    """Validate the parameter tree; returns the objects the simulation needs."""
    motor = MotorParams.from_mapping(tree.get("motor"))
    drive = DriveParams.from_mapping(tree.get("drive"))
    sc_map = dict(tree.get("scenario") or {})
    noise = (tree.get("noise") or {}).get("power", -1.0)
    if not isinstance(noise, (int, float)) or isinstance(noise, bool) or not math.isfinite(noise):
        raise ParameterError(f"noise.power must be a number, got {noise!r}")
    if noise >= 0:
        sc_map["noise_power"] = float(noise)
    scenario = scenario_from_mapping(sc_map)
    out = {"motor": motor, "drive": drive, "scenario": scenario}
    for key, kind, minimum, strict in (
        ("sample_rate", float, 0, True),
        ("batch_size", int, 1, False),
        ("real_time_factor", float, 0, False),
        ("max_step", float, 0, True),
        ("qos_depth", int, 1, False),
        ("truth_every", int, 1, False),
        ("seed", int, 0, False),
    ):
        out[key] = number(tree, key, kind, minimum, strict)
    if drive_mode(drive, scenario) == "foc":
        # the controller checks its bandwidth against the sample period
        make_simulator(motor, drive, scenario, out["sample_rate"], out["max_step"])
    elif scenario.drive == "foc":
        raise ParameterError(
            f"scenario {scenario.name} is written for drive.mode foc, not {drive.mode}"
        )
    # nothing is published into the void: the clock starts when the readers are there
    out["wait_for_subscribers"] = subscriber_wait(tree)
    out["publish_clock"] = flag(tree, "publish_clock")
    if tree.get("time_origin") not in ("zero", "now"):
        raise ParameterError(
            f"time_origin must be 'zero' or 'now', got {tree.get('time_origin')!r}"
        )
    out["time_origin"] = tree["time_origin"]
    enc = tree.get("encoder") or {}
    try:
        out["encoder"] = EncoderModel(
            counts=enc.get("counts", 4096),
            rate=float(enc.get("rate", 0.0)),
            latency=float(enc.get("latency", 0.0)),
            fault=str(enc.get("fault", "none")),
            fault_at=float(enc.get("fault_at", 0.0)),
            seed=out["seed"],
        )
    except (TypeError, ValueError) as exc:
        if isinstance(exc, ParameterError):
            raise
        raise ParameterError(f"encoder: {exc}") from None
    return out


class MotorSimNode(SuiteNode):
    """See the module docstring."""

    def __init__(self, **kwargs: Any):
        super().__init__("motor_sim", DEFAULTS, open_prefixes=("scenario.",), **kwargs)
        cfg = build(self.param_tree())
        self.cfg = cfg
        self.sim = make_simulator(
            cfg["motor"],
            cfg["drive"],
            cfg["scenario"],
            cfg["sample_rate"],
            cfg["max_step"],
            cfg["seed"],
        )
        dur = cfg["scenario"].duration
        self.total = math.inf if dur == 0 else int(round(dur * cfg["sample_rate"])) + 1
        self.origin_ns = (
            time.time_ns() // 1_000_000 * 1_000_000 if cfg["time_origin"] == "now" else 0
        )
        qos = data_qos(cfg["qos_depth"])
        self.batched = cfg["batch_size"] > 1
        if self.batched:
            self.pub_samples = self.create_publisher(cv.Float64MultiArray, cv.TOPIC_SAMPLES, qos)
        else:
            self.pub_i = self.create_publisher(cv.Vector3Stamped, cv.TOPIC_CURRENT, qos)
            self.pub_v = self.create_publisher(cv.Vector3Stamped, cv.TOPIC_VOLTAGE, qos)
        self.pub_truth = self.create_publisher(cv.JointState, cv.TOPIC_TRUTH, qos)
        # the drive's encoder (encoder.rate > 0), faults and all; the truth stays as it is
        self.encoder = SimulatedEncoder(cfg["encoder"])
        self.pub_encoder = (
            self.create_publisher(cv.JointState, cv.TOPIC_ENCODER, qos)
            if cfg["encoder"].rate > 0
            else None
        )
        self.pub_diag = self.create_publisher(DiagnosticArray, cv.TOPIC_DIAGNOSTICS, 10)
        self.pub_clock = (
            self.create_publisher(ClockMsg, cv.TOPIC_CLOCK, 10) if cfg["publish_clock"] else None
        )
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.wall0 = time.monotonic()
        self.published = 0
        self.done = False
        self.exit_code = 0
        self._behind = False
        self._waiting = cfg["wait_for_subscribers"] > 0
        self._gate = SubscriberGate(cfg["wait_for_subscribers"])
        if self._waiting:
            self.get_logger().info(
                f"waiting for {cfg['wait_for_subscribers']} subscriber(s) of the data topics "
                "before publishing (wait_for_subscribers)"
            )
        self._timer = self.create_timer(0.005, self._tick, clock=steady)
        self._diag_timer = self.create_timer(1.0, self._diagnostics, clock=steady)
        sc = cfg["scenario"]
        mode = f"batches of {cfg['batch_size']}" if self.batched else "per-sample pairs"
        drv = drive_mode(cfg["drive"], sc)
        if drv == "foc":
            drv = f"foc ({cfg['drive'].converter})"
        self.get_logger().info(
            f"scenario {sc.name}, {drv} drive, {dur:g} s at {cfg['sample_rate']:g} Hz, "
            f"{mode}, "
            f"real_time_factor {cfg['real_time_factor']:g}"
        )

    # -- generation ------------------------------------------------------------
    def _due(self) -> int:
        """Index one past the last sample due now."""
        rtf = self.cfg["real_time_factor"]
        fs = self.cfg["sample_rate"]
        if rtf == 0:  # as fast as the simulation computes (bounded per tick)
            want = self.sim.k + max(self.cfg["batch_size"], int(fs * 0.5))
        else:
            want = int((time.monotonic() - self.wall0) * rtf * fs) + 1
        return int(min(want, self.total))

    def _tick(self) -> None:
        if self.done:
            return
        if self._waiting:
            # Start the clock only when the expected subscribers are matched and
            # have acknowledged the first sample: nothing is published into the void.
            matched = min(p.get_subscription_count() for p in self._data_publishers())
            if not self._gate.ready(matched):
                return
            self._publish(
                self.sim.run(1 if not self.batched else min(self.cfg["batch_size"], self.total))
            )
            self._gate.confirm(self._data_publishers(), self.get_logger())
            self._waiting = False
            self.wall0 = time.monotonic()
            self.get_logger().info(
                f"{matched} subscribers matched and acknowledged the first sample: starting"
            )
        due = self._due()
        t_start = time.monotonic()
        bs = self.cfg["batch_size"]
        # Bounded work per tick keeps the executor responsive; what is not
        # done now is done at the next tick (slower, never skipped).
        while self.sim.k < due and time.monotonic() - t_start < 0.05:
            n = due - self.sim.k
            if self.batched:
                if n < bs and due < self.total:
                    break  # wait until a whole batch is due
                n = min(bs, n)
            else:
                n = min(n, 50)
            self._publish(self.sim.run(n))
        self._behind = self.sim.k < due - self.cfg["sample_rate"] * 0.1
        if self.sim.k >= self.total:
            self._finish_run()

    def _data_publishers(self):
        return [self.pub_samples] if self.batched else [self.pub_i, self.pub_v]

    def _publish(self, s) -> None:
        ns = [self.origin_ns + cv.sec_to_ns(t) for t in s.t.tolist()]
        te = self.cfg["truth_every"]
        if self.batched:
            t = cv.ns_to_sec(self.origin_ns) + s.t if self.origin_ns else s.t
            self.pub_samples.publish(cv.samples_msg(t, s.i_ab, s.v_ab))
        else:
            i_l = s.i_ab.tolist()
            v_l = s.v_ab.tolist()
            for k, stamp in enumerate(ns):
                self.pub_i.publish(cv.vector3_stamped(stamp, *i_l[k]))
                self.pub_v.publish(cv.vector3_stamped(stamp, *v_l[k]))
        truth_idx = [k for k in range(len(ns)) if (self.published + k) % te == 0]
        for k in truth_idx:
            self.pub_truth.publish(cv.joint_state_msg(ns[k], s.theta[k], s.omega[k], s.tau_e[k]))
        if self.pub_encoder is not None:
            for t_read, pos, vel in self.encoder.readings(s.t, s.theta):
                stamp = self.origin_ns + cv.sec_to_ns(t_read)
                self.pub_encoder.publish(cv.encoder_reading_msg(stamp, pos, vel))
        self.published += len(ns)
        if self.pub_clock is not None:
            msg = ClockMsg()
            msg.clock = cv.time_msg(ns[-1])
            self.pub_clock.publish(msg)

    def _finish_run(self) -> None:
        # Reliable delivery needs the writer alive until the readers have
        # acknowledged (Fast DDS heartbeats come every few seconds at most).
        for pub in self._data_publishers() + [self.pub_truth]:
            pub.wait_for_all_acked(Duration(seconds=3.0))
        self._diagnostics()
        self.get_logger().info(f"scenario finished: {self.published} samples published")
        self.done = True

    def _diagnostics(self) -> None:
        if self._waiting:
            self.pub_diag.publish(
                diagnostic_array(
                    self,
                    "simulation",
                    WARN,
                    "waiting for subscribers",
                    {
                        "scenario": self.cfg["scenario"].name,
                        "sim_time_s": 0.0,
                        "samples_published": 0,
                    },
                )
            )
            return
        elapsed = max(time.monotonic() - self.wall0, 1e-9)
        t_sim = self.sim.k / self.cfg["sample_rate"]
        level, text = (
            (WARN, "behind the requested real-time factor")
            if self._behind
            else (OK, "running" if not self.done else "finished")
        )
        self.pub_diag.publish(
            diagnostic_array(
                self,
                "simulation",
                level,
                text,
                {
                    "scenario": self.cfg["scenario"].name,
                    "sim_time_s": t_sim,
                    "samples_published": self.published,
                    "sample_rate_hz": self.cfg["sample_rate"],
                    "real_time_factor_achieved": t_sim / elapsed,
                    "omega_true": self.sim.omega,
                },
            )
        )


def main(args: list[str] | None = None) -> int:
    return run(MotorSimNode, "motor_sim", args)


if __name__ == "__main__":
    raise SystemExit(main())
