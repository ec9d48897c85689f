"""speed_estimator: omega_hat from the stator currents and voltages.

Subscribes to motor/current_ab + motor/voltage_ab (paired by exact stamp) and
to motor/samples_ab (batches), optionally motor/joint_state (truth). A
Vector3Stamped whose frame_id ends in ``abc`` holds phase values a, b, c
(amplitude-invariant Clarke transform; the zero sequence is reported in the
diagnostics, not used). With a method that needs only the current
(``frequency``, ``frequency_rls``) and no publisher of motor/voltage_ab, the
currents are estimated alone, without waiting for pairs (diagnostics key
``inputs``: ``current``; else ``current+voltage``). The same holds when a
voltage publisher is there but silent: after ``voltage_timeout`` seconds of
currents without a voltage these methods run on the current alone (with the
currents that waited), the diagnostics say why, and a voltage that comes
back is paired again (counted in ``voltage_returns``). Runs the
core estimator named by estimator.method with the samples' own stamps and
publishes estimator/speed, the virtual encoder estimator/joint_state (one
joint, ``joint_name``: velocity omega_hat, position the rotor angle where the
method has one, flux_pll or hybrid; see :mod:`sensorless_speed.encoder`), optionally
estimator/regression, and diagnostics at about 1 Hz (``angle_error_rms``
where the truth has a position). All the logic lives in
:class:`sensorless_speed.session.EstimationSession`; this node moves messages.

Online identification (``identify.online``, default off): the node keeps the last
``identify.window`` seconds of accepted samples and fits them every ``identify.period``
seconds in a worker process (:class:`sensorless_speed.identify.online.OnlineIdentifier`;
the estimate never waits for it), publishes each fit on estimator/motor_model
(diagnostic_msgs/DiagnosticStatus: ``<parameter>``, ``<parameter>_std_error``, ``u_dt``,
``fits``; the message says what was refused) and in the diagnostics (``model/...``),
hands the model to a model-based method (the configured value of a parameter the newest
fit does not determine, the identified one of every other; the dead-time voltage where
it is determined and ``estimator.dead_time_voltage`` is 0), and writes it as a params
file at ``identify.out`` on the service ``~/save_model`` (std_srvs/Trigger).

Per-sample input is processed on arrival together with whatever else is
already queued (up to ``max_group`` messages): at low rates each pair gets its
own estimator/speed message, under load one message covers a group (stamp =
newest sample). A timer every ``process_period`` catches stragglers. A
group's estimate is published as soon as the estimator has run; truth
matching and the statistics of the diagnostics come after it.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistWithCovarianceStamped, Vector3Stamped
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import JointState
from sensorless_speed.encoder import VirtualEncoder
from sensorless_speed.estimators import needs_voltage
from sensorless_speed.identify.online import OnlineIdentifier, OnlineOptions
from sensorless_speed.identify.params_file import params_text
from sensorless_speed.loss import LossBook
from sensorless_speed.params import (
    PAPER_METHODS,
    EstimatorParams,
    MotorParams,
    ParameterError,
    field_defaults,
)
from sensorless_speed.session import EstimationSession
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from sensorless_speed import kernels

from .. import convert as cv
from ..inputs import INPUTS, waiting_hint
from .common import (
    LEVEL_NAMES,
    SuiteNode,
    data_qos,
    diagnostic_array,
    flag,
    input_qos,
    number,
    run,
)

DEFAULTS: dict[str, Any] = {
    **{f"motor.{k}": v for k, v in field_defaults(MotorParams).items()},
    **{f"estimator.{k}": v for k, v in vars(EstimatorParams()).items()},
    "publish_regression": False,
    "diagnostics_period": 1.0,
    "stale_timeout": 2.0,
    "voltage_timeout": 1.0,
    "pair_buffer": 1000,
    "qos_depth": 1000,
    "process_period": 0.02,
    "max_group": 256,
    "reset_jump": 0.5,
    "stamp_confirm": 3,
    "residual_warn": 0.05,
    "excitation_warn": 0.5,
    "joint_name": "rotor",
    "identify.online": False,
    "identify.window": 10.0,
    "identify.period": 2.0,
    "identify.drift": True,
    "identify.out": "identified_motor.yaml",
}

IDENTIFY_KEYS = (
    "identify.online",
    "identify.window",
    "identify.period",
    "identify.drift",
    "identify.out",
)
_POSITIVE = (
    "diagnostics_period",
    "stale_timeout",
    "voltage_timeout",
    "process_period",
    "reset_jump",
)
_COUNTS = ("pair_buffer", "qos_depth", "max_group", "stamp_confirm")


def build(tree: dict[str, Any]) -> dict[str, Any]:
    """Validate the parameter tree (raises ParameterError naming the parameter)."""
    out: dict[str, Any] = {
        "motor": MotorParams.from_mapping(tree.get("motor")),
        "estimator": EstimatorParams.from_mapping(tree.get("estimator")),
    }
    for key in _POSITIVE:
        out[key] = number(tree, key, float, 0, strict=True)
    for key in ("residual_warn", "excitation_warn"):
        out[key] = number(tree, key, float, 0)
    for key in _COUNTS:
        out[key] = number(tree, key, int, 1)
    out["publish_regression"] = flag(tree, "publish_regression")
    name = tree.get("joint_name")
    if not isinstance(name, str) or not name:
        raise ParameterError(f"joint_name must be a non-empty string, got {name!r}")
    out["joint_name"] = name
    ident = tree.get("identify") or {}
    given = {f"identify.{k}": v for k, v in ident.items()}
    flat = {k: given.get(k, DEFAULTS[k]) for k in IDENTIFY_KEYS}
    out["identify_online"] = flag(flat, "identify.online")
    window = number(flat, "identify.window", float, 0, strict=True)
    period = number(flat, "identify.period", float, 0, strict=True)
    out["identify_options"] = OnlineOptions(
        window_s=window,
        period_s=period,
        min_span_s=min(2.0, window),
        drift=flag(flat, "identify.drift"),
    )
    path = flat["identify.out"]
    if not isinstance(path, str) or not path:
        raise ParameterError(f"identify.out must be a file path, got {path!r}")
    out["identify_out"] = path
    return out


class EstimatorBody:
    """What speed_estimator does, for the plain node and the managed one alike.

    :meth:`_start_estimating` creates the session, the subscriptions, the
    publishers (with the node's publisher factory: plain or lifecycle) and the
    timers; :meth:`_stop_estimating` destroys them again.
    """

    session: EstimationSession | None = None
    _speed_out = None  # the estimator/speed message, filled again for each publish

    def _start_estimating(self, cfg: dict[str, Any], make_publisher) -> None:
        self.cfg = cfg
        # compile (or load from the disk cache) before the first sample can arrive
        kernels.warm_up()
        self.session = EstimationSession(
            cfg["motor"],
            cfg["estimator"],
            cfg["pair_buffer"],
            cfg["reset_jump"],
            cfg["stamp_confirm"],
        )
        self.session.input_hint = waiting_hint()
        qos = data_qos(cfg["qos_depth"])
        self.pub_speed = make_publisher(TwistWithCovarianceStamped, cv.TOPIC_SPEED, qos)
        self.pub_reg = make_publisher(Float64MultiArray, cv.TOPIC_REGRESSION, qos)
        # the virtual encoder: where a robot stack reads its encoder
        self.pub_joint = make_publisher(JointState, cv.TOPIC_JOINT_ESTIMATE, qos)
        self.encoder = VirtualEncoder(cfg["motor"].n_p)
        self._joint_out: JointState | None = None
        # inputs KEEP_ALL: a KEEP_ALL publisher (bag_player at rate 0) waits for us
        qos = input_qos(0)
        #: messages lost on the way, from publication sequence numbers (as bag_recorder)
        self.loss = LossBook()
        self._loss_i = self.loss.counter(cv.TOPIC_CURRENT)
        self._loss_v = self.loss.counter(cv.TOPIC_VOLTAGE)
        self._loss_b = self.loss.counter(cv.TOPIC_SAMPLES)
        self._lost_logged = 0
        # diagnostics stay a plain publisher: an inactive managed node still reports
        self.pub_diag = self.create_publisher(DiagnosticArray, cv.TOPIC_DIAGNOSTICS, 10)
        # one subscription a transport of the input seam, each with its handler
        handlers = {
            "current": self._on_current,
            "voltage": self._on_voltage,
            "samples": self._on_batch,
            "truth": self._on_truth,
        }
        subs = {
            role: self.create_subscription(t.message_class(), t.topic, handlers[role], qos)
            for role, t in INPUTS.items()
        }
        self._sub_i, self._sub_v, self._sub_b = subs["current"], subs["voltage"], subs["samples"]
        self._subs = list(subs.values())
        self._decode_half = INPUTS["current"].live  # current and voltage alike
        self._decode_batch = INPUTS["samples"].live
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._last_input: float | None = None
        self._resets_logged = 0
        self._last_diag = time.monotonic()
        self._malformed_logged = -np.inf
        self.last_level: int | None = None
        self.last_status: tuple[int, str, dict] | None = None
        self._voltage_seen = False
        self._voltage_publishers = 0
        #: monotonic times of the newest voltage and of the first current [s]
        self._last_voltage: float | None = None
        self._first_current: float | None = None
        #: a voltage publisher exists but fell silent: running on the current alone
        self._voltage_silent = False
        self.voltage_timeouts = 0
        self.voltage_returns = 0
        # stamps estimated on the current alone (bounded): their voltage, if one comes
        # after the voltage publisher is discovered, is counted late, not unpaired
        self._alone: OrderedDict[int, None] = OrderedDict()
        self._topic_v = self.resolve_topic_name(cv.TOPIC_VOLTAGE)
        self._timers_made = [
            self.create_timer(0.25, self._count_voltage_publishers, clock=steady),
            self.create_timer(cfg["process_period"], self._flush, clock=steady),
            self.create_timer(cfg["diagnostics_period"], self._diagnostics, clock=steady),
        ]
        self._start_identifying(cfg, make_publisher)
        m, e = cfg["motor"], cfg["estimator"]
        auto = e.auto_bandwidth and e.method not in PAPER_METHODS
        gain = "from the signals" if auto else f"{e.law_gain(e.method):g}"
        self.get_logger().info(
            f"method {e.method}, gain {gain}, L {m.L:g} H, lambda_m {m.lambda_m:g} Wb, n_p {m.n_p}"
        )

    # -- online identification ------------------------------------------------------
    identifier: OnlineIdentifier | None = None
    _save_srv = None

    def _start_identifying(self, cfg: dict[str, Any], make_publisher) -> None:
        """The identifier, its worker process, its timer, topic and service
        (``identify.online``)."""
        self.identifier = None
        if not cfg["identify_online"]:
            return
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        # a spawned worker (a forked one would inherit rclpy's threads and sockets), at the
        # lowest CPU priority: where the cores are few the fit waits, not the estimate
        pool = ProcessPoolExecutor(
            max_workers=1,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_lowest_priority,
        )
        self.identifier = OnlineIdentifier(cfg["motor"], cfg["identify_options"], pool)
        self._ident_resets = self.session.resets
        self.session.sink = self._identify_samples
        self.pub_model = self.create_publisher(DiagnosticStatus, cv.TOPIC_MOTOR_MODEL, 10)
        self._save_srv = self.create_service(Trigger, "~/save_model", self._save_model)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timers_made.append(self.create_timer(0.25, self._poll_identify, clock=steady))
        self._configured_u_dt = cfg["estimator"].dead_time_voltage
        opts = cfg["identify_options"]
        self.get_logger().info(
            f"online identification: the last {opts.window_s:g} s fitted every "
            f"{opts.period_s:g} s; ~/save_model writes {cfg['identify_out']}"
        )

    def _identify_samples(self, t: np.ndarray, i_ab: np.ndarray, v_ab: np.ndarray) -> None:
        if self.session.resets != self._ident_resets:  # a new run: its stamps start again
            self._ident_resets = self.session.resets
            self.identifier.clear()
        self.identifier.add(t, i_ab, v_ab)

    def _poll_identify(self) -> None:
        ident = self.identifier
        if ident is None or not ident.poll():
            return
        msg = DiagnosticStatus()
        msg.name = f"{self.get_name()}: motor model"
        msg.hardware_id = "pmsm"
        summary = ident.summary()
        msg.values = [KeyValue(key=k, value=repr(v)) for k, v in summary.items()]
        if ident.result is None:
            msg.level = bytes([1])
            msg.message = f"nothing identified: {ident.failure}"
        else:
            msg.level = bytes([0])
            refused = "; ".join(ident.result.refused.values())
            msg.message = "identified" + (f" (refused: {refused})" if refused else "")
            self._hand_model()
        self.pub_model.publish(msg)

    def _hand_model(self) -> None:
        """The identified model to a model-based method (and the dead-time voltage where
        it is determined and none was configured)."""
        from dataclasses import replace

        from sensorless_speed.methods import METHODS

        est = self.session.estimator
        if not METHODS[est.method].model_based:
            return
        model = self.identifier.model()
        try:
            est.set_motor(model)
        except ParameterError as exc:
            self.get_logger().warning(f"identified model not used: {exc}")
            return
        u_dt = self.identifier.dead_time_voltage()
        if u_dt is not None and self._configured_u_dt == 0.0:
            est.set_params(replace(est.params, dead_time_voltage=u_dt))

    def _save_model(self, request, response):
        """~/save_model: the newest fit as a params file at ``identify.out``."""
        ident = self.identifier
        if ident is None or ident.result is None:
            response.success = False
            response.message = "no model yet: " + (
                ident.failure if ident and ident.failure else "no fit has finished"
            )
            return response
        path = self.cfg["identify_out"]
        m = self.cfg["motor"]
        window = ident.result_window or (0.0, 0.0)
        header = [
            f"speed_estimator online identification, fit {ident.fits}, the samples of "
            f"{window[1] - window[0]:.1f} s"
        ]
        try:
            with open(path, "w") as f:
                f.write(params_text(ident.result, m.n_p, m.scaling, header))
        except OSError as exc:
            response.success = False
            response.message = f"cannot write {path}: {exc.strerror}"
            return response
        response.success = True
        response.message = path
        return response

    def _stop_estimating(self) -> None:
        """Destroy what :meth:`_start_estimating` made (the session with it)."""
        if self.session is None:
            return
        if self.identifier is not None:
            self.identifier.executor.shutdown(wait=False, cancel_futures=True)
            self.destroy_service(self._save_srv)
            self.destroy_publisher(self.pub_model)
            self.identifier = None
        for sub in self._subs:
            self.destroy_subscription(sub)
        for timer in self._timers_made:
            self.destroy_timer(timer)
        for pub in (self.pub_speed, self.pub_reg, self.pub_joint):
            if hasattr(self, "destroy_lifecycle_publisher") and hasattr(pub, "on_activate"):
                self.destroy_lifecycle_publisher(pub)
            else:
                self.destroy_publisher(pub)
        self.destroy_publisher(self.pub_diag)
        self.session = None

    # -- parameters ---------------------------------------------------------------
    def _apply(self, tree: dict[str, Any]) -> None:
        cfg = build(tree)  # raises with the reason: the change is refused
        if self.session is None:  # a managed node before configure: checked only
            return
        self.session.configure(cfg["motor"], cfg["estimator"])
        if self.identifier is not None:
            # the configured model changed: what the fits do not determine comes from it
            self.identifier.configured = cfg["motor"]
            self._configured_u_dt = cfg["estimator"].dead_time_voltage
            if self.identifier.result is not None:
                self._hand_model()
        if (
            cfg["motor"].n_p != self.encoder.n_p
            or cfg["estimator"].method != self.cfg["estimator"].method
        ):
            self.encoder = VirtualEncoder(cfg["motor"].n_p)
        if cfg["estimator"].method != self.cfg["estimator"].method:
            self.get_logger().info(f"method changed to {cfg['estimator'].method}")
        self.cfg.update(
            {
                k: cfg[k]
                for k in (
                    "motor",
                    "estimator",
                    "publish_regression",
                    "residual_warn",
                    "excitation_warn",
                    "stale_timeout",
                    "voltage_timeout",
                    "joint_name",
                )
            }
        )
        self._joint_out = None  # the joint's name may have changed

    # -- input ----------------------------------------------------------------------
    def _now_ns(self) -> int:
        clock = self.get_clock()
        if clock.ros_time_is_active:  # use_sim_time: /clock
            return clock.now().nanoseconds
        # ROS time without /clock is the system clock: the same value without
        # building rclpy Time objects (a tenth of a batch's cost in the live node)
        return time.time_ns()

    def _on_current(self, msg: Vector3Stamped) -> None:
        self._last_input = time.monotonic()
        # the events executor hands no MessageInfo: a message without its number
        self._half("i", msg, None)
        self._drain()

    def _on_voltage(self, msg: Vector3Stamped) -> None:
        self._last_input = time.monotonic()
        self._half("v", msg, None)
        self._drain()

    def _count_voltage_publishers(self) -> None:
        self._voltage_publishers = self.count_publishers(self._topic_v)

    def _current_only(self) -> bool:
        """No voltage exists on the bus (or it fell silent) and the method can do without it."""
        if needs_voltage(self.cfg["estimator"].method):
            return False
        if self._voltage_silent:
            return True
        if not self._voltage_seen and self._voltage_publishers == 0:
            return True
        since = self._last_voltage if self._last_voltage is not None else self._first_current
        if since is None or self._last_input - since <= self.cfg["voltage_timeout"]:
            return False
        self._voltage_silent = True
        self.voltage_timeouts += 1
        released = self.session.release_currents()
        self.get_logger().warning(
            f"no {cv.TOPIC_VOLTAGE} for {self._last_input - since:.1f} s "
            f"({self._voltage_publishers} publisher(s)): {self.cfg['estimator'].method} runs on "
            f"the current alone ({released} waiting currents taken)"
        )
        return True

    def _voltage_back(self) -> None:
        self._voltage_silent = False
        self.voltage_returns += 1
        self.get_logger().info(f"{cv.TOPIC_VOLTAGE} is back: current and voltage paired again")

    def _half(self, stream: str, msg: Vector3Stamped, seq: int | None) -> None:
        if self._last_input is None:
            self._last_input = time.monotonic()
        ns, x, y, zero = self._decode_half(msg)
        (self._loss_i if stream == "i" else self._loss_v).observe(seq, ns)
        if zero is not None:
            self.session.note_zero_sequence(stream, zero)
        if stream == "v":
            self._voltage_seen = True
            self._last_voltage = self._last_input
            if self._voltage_silent:
                self._voltage_back()
            if self._alone and ns in self._alone:
                # its current was estimated alone before this publisher was discovered
                del self._alone[ns]
                self.session.voltage_late += 1
                return
        if stream == "i" and self._first_current is None:
            self._first_current = self._last_input
        if stream == "i" and self._current_only():
            self.session.add_current_only(ns, x, y)
            self._alone[ns] = None
            if len(self._alone) > 4 * self.cfg["pair_buffer"]:
                self._alone.popitem(last=False)
            self.session.inputs = "current"
            return
        self.session.inputs = "current+voltage"
        self.session.add_half(stream, ns, x, y)

    def _drain(self) -> None:
        """Take the messages already waiting, then estimate once for all completed pairs.

        One executor wake-up per message costs more than the estimate itself;
        taking the queue directly lets a busy node process large groups (its
        throughput), while at low rates every pair is processed on arrival
        (its latency).
        """
        self._last_input = time.monotonic()
        budget = self.cfg["max_group"]
        while budget > 0:
            got = 0
            for stream, sub in (("i", self._sub_i), ("v", self._sub_v)):
                with sub.handle:
                    for _ in range(min(budget, 64)):
                        taken = sub.handle.take_message(sub.msg_type, sub.raw)
                        if taken is None:
                            break
                        self._half(stream, taken[0], taken[1].get("publication_sequence_number"))
                        got += 1
            budget -= got
            if got == 0:
                break
        self._flush()

    def _on_batch(self, msg: Float64MultiArray) -> None:
        """A batch, and the batches already queued behind it, estimated as one group.

        As for pairs (:meth:`_drain`): a node that falls behind takes what
        waits in one go instead of paying an executor wake-up and a group's
        fixed cost per message; a node that keeps up estimates each on arrival.
        """
        self._last_input = time.monotonic()
        tables = []
        budget = self.cfg["max_group"]
        seq = None
        while msg is not None:
            self._loss_b.observe(seq)
            try:
                tables.append(self._decode_batch(msg))
            except cv.MalformedMessage as exc:
                self.session.note_malformed()
                self._warn_malformed(exc)
            budget -= 1
            msg = None
            if budget > 0:
                sub = self._sub_b
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is not None:
                    msg, seq = taken[0], taken[1].get("publication_sequence_number")
        if not tables:
            return
        self._flush()  # keep time order with any per-sample input
        self.session.inputs = "current+voltage"
        rows = tables[0] if len(tables) == 1 else np.concatenate(tables)
        ns, bad = cv.rows_to_ns(rows[:, 0])
        self._publish(
            self.session.process(
                ns, rows[:, 1:3], rows[:, 3:5], self._now_ns(), bad, self._publish_speed
            )
        )

    def _warn_malformed(self, exc: Exception) -> None:
        # throttled here: rclpy's own throttle inspects the caller's frame and
        # source file on every call (~0.4 ms), which a stream of bad batches would pay
        now = time.monotonic()
        if now - self._malformed_logged >= 5.0:
            self._malformed_logged = now
            self.get_logger().warning(f"malformed motor/samples_ab refused: {exc}")

    def _on_truth(self, msg: JointState) -> None:
        ns = cv.stamp_ns(msg.header.stamp)
        w = INPUTS["truth"].live(msg)
        if w is not None:
            self.session.add_truth(ns, w)
        pos = cv.parse_truth_position(msg)
        if pos is not None:
            self.encoder.add_truth(ns, pos)

    # -- output ---------------------------------------------------------------------
    def _flush(self) -> None:
        if self.session.pending:
            self._publish(self.session.flush(self._now_ns(), self._publish_speed))

    def _publish_speed(self, stamp_ns: int, omega_hat: float, variance: float) -> None:
        """estimator/speed; the session calls it before its bookkeeping (latency)."""
        self._speed_out = cv.speed_msg(stamp_ns, omega_hat, variance, reuse=self._speed_out)
        self.pub_speed.publish(self._speed_out)
        pos = self.encoder.update(stamp_ns, self.session.estimator.rotor_angle(), omega_hat)
        self._joint_out = cv.encoder_msg(
            stamp_ns, self.cfg["joint_name"], omega_hat, pos, reuse=self._joint_out
        )
        self.pub_joint.publish(self._joint_out)

    def _publish(self, out) -> None:
        if out is None or out.stamp_ns is None:
            return
        resets = self.session.resets
        if resets != self._resets_logged:
            self._resets_logged = resets
            self.encoder.reset()
            self.get_logger().warning(self.session.last_event)
        if not out.emitted:  # a group split by a reset: its final estimate
            self._publish_speed(out.stamp_ns, out.omega_hat, out.variance)
        if self.cfg["publish_regression"]:
            b = out.batch
            acc = b.accepted
            t = cv.ns_to_sec(out.ns[acc])
            rows = np.column_stack((t, b.psi[acc], b.phi[acc], b.omega_hat[acc], out.error))
            self.pub_reg.publish(cv.regression_msg(rows))

    def _diagnostics(self) -> None:
        now = time.monotonic()
        period = now - self._last_diag
        self._last_diag = now
        since = None if self._last_input is None else now - self._last_input
        level, text, values = self.session.snapshot(
            period,
            since,
            self.cfg["stale_timeout"],
            self.cfg["residual_warn"],
            self.cfg["excitation_warn"],
        )
        method = self.cfg["estimator"].method
        if (
            needs_voltage(method)
            and not self._voltage_seen
            and self._voltage_publishers == 0
            and self.session.pairer.pending
        ):
            level = max(level, 1) if level != 3 else level
            text = (
                f"waiting for {cv.TOPIC_VOLTAGE}: method {method} needs the voltage "
                "(frequency and frequency_rls run on the current alone)"
            )
        lost = self.loss.total
        values["messages_lost"] = lost
        for topic, n in self.loss.by_topic().items():
            values[f"lost/{topic}"] = n
        if lost > self._lost_logged:
            where = ", ".join(f"{k} {v}" for k, v in self.loss.by_topic().items() if v)
            self.get_logger().warning(
                f"{lost - self._lost_logged} input messages lost since the last report "
                f"({lost} in all: {where})"
            )
            self._lost_logged = lost
        if self._voltage_silent:
            level = max(level, 1) if level != 3 else level
            text = (
                f"{cv.TOPIC_VOLTAGE} silent for more than {self.cfg['voltage_timeout']:g} s "
                f"({self._voltage_publishers} publisher(s)): {method} runs on the current alone"
            )
        angle_rms = self.encoder.error_rms()
        if angle_rms is not None:
            values["angle_error_rms"] = angle_rms
        if self.identifier is not None:
            for k, v in self.identifier.summary().items():
                values[f"model/{k}"] = v
        values["voltage_timeouts"] = self.voltage_timeouts
        values["voltage_returns"] = self.voltage_returns
        values["level"] = level  # numeric too, for plotting tools (PlotJuggler, Foxglove)
        # readers matched by estimator/speed: who hears the estimate (and a readiness
        # signal: an estimate published before a reader matched is lost to it)
        values["speed_subscribers"] = self.pub_speed.get_subscription_count()
        if level != self.last_level:
            line = f"diagnostics {LEVEL_NAMES[level]}: {text}"
            if level == 0:  # rclpy wants one severity per call site
                self.get_logger().info(line)
            else:
                self.get_logger().warning(line)
        self.last_level = level
        self.last_status = (level, text, values)
        self.pub_diag.publish(diagnostic_array(self, "speed estimate", level, text, values))

    def finish(self) -> None:
        """Process what is waiting and log a summary (on shutdown)."""
        if self.session is None:
            return
        self._flush()
        if self.identifier is not None:
            self.identifier.executor.shutdown(wait=False, cancel_futures=True)
        s = self.session
        self.get_logger().info(
            f"stopped: {s.samples_in} samples in, {s.samples_used} used, {s.samples_rejected} "
            f"rejected, {s.pairer.dropped} unpaired, {s.resets} resets; "
            f"omega_hat {s.estimator.omega_hat:.6f} rad/s, {self.loss.total} lost"
        )


def _lowest_priority() -> None:
    """The identification worker's start: the lowest scheduling priority (where the OS
    has one)."""
    import os

    try:
        os.nice(19)
    except (AttributeError, OSError):  # no nice() here, or not allowed: run as it is
        pass


class SpeedEstimatorNode(EstimatorBody, SuiteNode):
    """See the module docstring."""

    def __init__(self, **kwargs: Any):
        SuiteNode.__init__(self, "speed_estimator", DEFAULTS, **kwargs)
        self._start_estimating(build(self.param_tree()), self.create_publisher)
        self.validate_on_set(self._apply)

    def destroy_node(self) -> None:
        # the identification's worker process goes with the node
        if self.identifier is not None:
            self.identifier.executor.shutdown(wait=False, cancel_futures=True)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    # the events executor: per message, about 0.3 ms less of rclpy's wait-set work
    # (docs/results.md, Performance); SENSORLESS_EXECUTOR=single for the classic one
    return run(SpeedEstimatorNode, "speed_estimator", args, executor="events")


if __name__ == "__main__":
    raise SystemExit(main())
