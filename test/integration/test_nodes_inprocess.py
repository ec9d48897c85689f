"""sim + estimator in one process with rclpy executors: agreement with the core, diagnostics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistWithCovarianceStamped, Vector3Stamped
from helpers import DiagProbe
from rclpy.parameter import Parameter
from sensorless_speed.estimators import estimate
from sensorless_speed.params import DriveParams, EstimatorParams, MotorParams, ParameterError
from sensorless_speed.scenarios import paper_step
from sensorless_speed.simulate import simulate
from sensorless_speed_ros.nodes.common import data_qos
from sensorless_speed_ros.nodes.motor_sim import MotorSimNode
from sensorless_speed_ros.nodes.speed_estimator import SpeedEstimatorNode
from std_msgs.msg import Float64MultiArray

from sensorless_speed_ros import convert as cv

REQUIRED_KEYS = {
    "omega_hat",
    "psi",
    "phi",
    "excitation",
    "residual_rms",
    "error",
    "error_rms",
    "samples_in",
    "samples_unpaired",
    "samples_rejected",
    "input_rate_hz",
    "latency_ms",
}


class Probe:
    """A test node recording estimator/speed and the estimator's diagnostics."""

    def __init__(self, ctx):
        self.node = ctx.add(ctx_node(ctx, "probe"))
        self.speed: list[tuple[int, float, float]] = []
        self.diag: list[tuple[int, str, dict]] = []
        self.node.create_subscription(
            TwistWithCovarianceStamped, cv.TOPIC_SPEED, self._speed, data_qos(1000)
        )
        self.node.create_subscription(DiagnosticArray, cv.TOPIC_DIAGNOSTICS, self._diag, 50)

    def wait_ready(self, ctx, timeout: float = 30.0) -> bool:
        """Spin until the estimator reports, in its diagnostics, a matched speed reader.

        Its publisher has then matched this probe (the only reader here), so the
        estimates it publishes next reach it (volatile QoS keeps none for a reader
        that matches late; seeing the publisher from this side is not enough: the
        writer matches the reader on its own discovery, and a fast estimator can
        publish a whole replay before that).
        """

        def matched() -> bool:
            return bool(self.diag) and float(self.diag[-1][2].get("speed_subscribers", "0")) > 0

        return ctx.spin_until(
            lambda: matched() and self.node.count_publishers(cv.TOPIC_SPEED) > 0, timeout
        )

    def _speed(self, m):
        self.speed.append(
            (cv.stamp_ns(m.header.stamp), m.twist.twist.angular.z, m.twist.covariance[35])
        )

    def _diag(self, m):
        for st in m.status:
            if st.name.startswith("speed_estimator"):
                self.diag.append((st.level[0], st.message, {kv.key: kv.value for kv in st.values}))


def ctx_node(ctx, name):
    import rclpy

    return rclpy.create_node(name, context=ctx.context)


def sim_params(**kw) -> list[Parameter]:
    base = {
        "scenario.name": "paper_step",
        "scenario.duration": 3.0,
        "scenario.step_time": 2.0,
        "real_time_factor": 0.0,
        "batch_size": 50,
        "wait_for_subscribers": 1,
    }
    base.update(kw)
    return [Parameter(k, value=v) for k, v in base.items()]


def est_params(**kw) -> list[Parameter]:
    base = {"diagnostics_period": 0.25}
    base.update(kw)
    return [Parameter(k, value=v) for k, v in base.items()]


def offline(duration=3.0, step_time=2.0, sample_rate=1000.0, method="paper", gain=0.0):
    """The same samples through the core's array API, with the same stamp rule."""
    s = simulate(
        paper_step(duration=duration, step_time=step_time),
        MotorParams(),
        DriveParams(),
        sample_rate=sample_rate,
    )
    ns = np.array([cv.sec_to_ns(t) for t in s.t], dtype=np.int64)
    r = estimate(ns / 1e9, s.i_ab, s.v_ab, MotorParams(), EstimatorParams(method=method, gain=gain))
    return s, r


def test_batched_pipeline_matches_core_offline(ros_ctx):
    # Both executors: SingleThreadedExecutor and MultiThreadedExecutor.
    est = ros_ctx.add(SpeedEstimatorNode(context=ros_ctx.context, parameter_overrides=est_params()))
    sim = ros_ctx.add(MotorSimNode(context=ros_ctx.context, parameter_overrides=sim_params()))
    probe = Probe(ros_ctx)
    assert ros_ctx.spin_until(lambda: sim.done, 60.0)
    assert ros_ctx.spin_until(lambda: est.session.samples_in >= 3001, 20.0)
    assert ros_ctx.spin_until(
        lambda: (
            probe.diag
            and probe.diag[-1][2]["samples_in"] == "3001"
            and probe.speed
            and probe.speed[-1][0] == cv.sec_to_ns(3.0)
        ),
        5.0,
    )
    s, r = offline()
    assert est.session.samples_in == len(s.t) == 3001
    assert est.session.samples_rejected == 0 and est.session.pairer.dropped == 0
    assert est.session.estimator.omega_hat == pytest.approx(r.omega_hat[-1], abs=1e-9)
    # estimator/speed: the last message carries the newest sample's stamp and estimate.
    stamp, w_hat, var = probe.speed[-1]
    assert stamp == cv.sec_to_ns(3.0)
    assert w_hat == pytest.approx(r.omega_hat[-1], abs=1e-9)
    assert var >= 0
    # The paper's bias at 66 rad/s: about 25.69 against 22.
    assert 25.0 < w_hat < 26.5
    # Diagnostics report the error at the newest stamp against the truth (the
    # MultiThreadedExecutor may deliver an older diagnostics message last, and on a loaded
    # machine the input may have gone stale before the test reads: any message will do).
    expected_error = s.omega[-1] - r.omega_hat[-1]

    def reported():
        for d in probe.diag:
            if abs(float(d[2].get("error", "nan")) - expected_error) < 1e-6:
                return d[2]
        return None

    assert ros_ctx.spin_until(lambda: reported() is not None, 5.0), probe.diag[-1]
    assert REQUIRED_KEYS <= set(reported())


def test_per_sample_pairs_match_batches(ros_single):
    ctx = ros_single
    est = ctx.add(SpeedEstimatorNode(context=ctx.context, parameter_overrides=est_params()))
    sim = ctx.add(
        MotorSimNode(
            context=ctx.context,
            parameter_overrides=sim_params(
                batch_size=1, sample_rate=200.0, real_time_factor=1.0, **{"scenario.duration": 2.0}
            ),
        )
    )
    assert ctx.spin_until(lambda: sim.done, 30.0)
    assert ctx.spin_until(lambda: est.session.samples_in >= 401, 10.0)
    _, r = offline(duration=2.0, sample_rate=200.0)
    assert est.session.samples_in == 401 and est.session.pairer.dropped == 0
    assert est.session.estimator.omega_hat == pytest.approx(r.omega_hat[-1], abs=1e-9)


class Injector:
    """Publishes hand-made measurements to the estimator."""

    def __init__(self, ctx):
        self.node = ctx.add(ctx_node(ctx, "injector"))
        q = data_qos(1000)
        self.i = self.node.create_publisher(Vector3Stamped, cv.TOPIC_CURRENT, q)
        self.v = self.node.create_publisher(Vector3Stamped, cv.TOPIC_VOLTAGE, q)
        self.b = self.node.create_publisher(Float64MultiArray, cv.TOPIC_SAMPLES, q)

    def pair(self, ns, i, v, send_v=True):
        self.i.publish(cv.vector3_stamped(ns, *i))
        if send_v:
            self.v.publish(cv.vector3_stamped(ns, *v))


def _good(k):
    # A rotating current and voltage (excited); values need not be physical here.
    a = 0.06 * k
    return (90 * math.cos(a), 90 * math.sin(a)), (60 * math.cos(a + 0.3), 60 * math.sin(a + 0.3))


@pytest.fixture
def injected(ros_single):
    ctx = ros_single
    est = ctx.add(SpeedEstimatorNode(context=ctx.context, parameter_overrides=est_params()))
    inj = Injector(ctx)
    probe = Probe(ctx)
    assert ctx.spin_until(
        lambda: inj.i.get_subscription_count() and inj.b.get_subscription_count(), 10.0
    )
    return ctx, est, inj, probe


def _wait_status(ctx, probe, pred, timeout=5.0):
    start = len(probe.diag)
    ok = ctx.spin_until(lambda: any(pred(d) for d in probe.diag[start:]), timeout)
    return ok, probe.diag[start:]


def test_good_input_is_ok_then_bad_inputs_are_counted_and_reported(injected):
    ctx, est, inj, probe = injected
    for k in range(400):
        inj.pair(k * 1_000_000, *_good(k))
        if k % 50 == 0:
            ctx.spin_for(0.01)
    ok, _ = _wait_status(ctx, probe, lambda d: d[0] == 0)
    assert ok, probe.diag[-3:]
    ns0 = 400 * 1_000_000
    # NaN current, a dropped voltage, a duplicate stamp, a malformed batch.
    inj.pair(ns0, (math.nan, 1.0), (1.0, 1.0))
    inj.pair(ns0 + 1_000_000, (1.0, 1.0), (1.0, 1.0), send_v=False)
    inj.pair(ns0 + 2_000_000, *_good(402))
    inj.pair(ns0 + 2_000_000 - 500_000, *_good(403))  # out of order (small step back)
    bad = Float64MultiArray()
    bad.data = [1.0, 2.0, 3.0]
    inj.b.publish(bad)
    for k in range(404, 420):
        inj.pair(k * 1_000_000, *_good(k))
    ok, seen = _wait_status(ctx, probe, lambda d: d[0] == 1 and "malformed" in d[1])
    assert ok, seen
    assert ctx.spin_until(lambda: est.session.samples_in == 400 + 3 + 16, 5.0), (
        est.session.samples_in,
        est.session.pairer.pending,
    )
    s = est.session
    assert s.samples_rejected == 2  # NaN and out of order
    assert s.batches_malformed == 1
    assert s.pairer.pending == 1  # the current without voltage still waits
    assert s.samples_in == s.samples_used + s.samples_rejected == 400 + 3 + 16
    assert all(math.isfinite(w) for _, w, _ in probe.speed)
    text = " ".join(d[1] for d in seen)
    assert "rejected" in text
    # Still alive: new samples keep producing estimates. After a gap of 80
    # periods the third sample confirms the time base (the first two are outliers).
    n = len(probe.speed)
    for k in (500, 501, 502):
        inj.pair(k * 1_000_000, *_good(k))
    assert ctx.spin_until(lambda: len(probe.speed) > n, 3.0)
    assert probe.speed[-1][0] == 502 * 1_000_000 and est.session.resets == 0


def test_a_stream_of_malformed_batches_is_counted_and_logged_once(injected, monkeypatch):
    ctx, est, inj, _ = injected
    lines: list[str] = []
    real = est.get_logger()

    class Logger:  # records the warnings, passes the rest on
        def warning(self, msg, **kw):
            lines.append(msg)

        def __getattr__(self, name):
            return getattr(real, name)

    monkeypatch.setattr(est, "get_logger", lambda: Logger())
    bad = Float64MultiArray()
    bad.data = [1.0, 2.0, 3.0]
    for _ in range(300):
        inj.b.publish(bad)
    assert ctx.spin_until(lambda: est.session.batches_malformed == 300, 10.0), (
        est.session.batches_malformed
    )
    # every one counted, one line for the lot (the throttle: 5 s); the diagnostics
    # may warn too, in their own words
    refused = [ln for ln in lines if "malformed motor/samples_ab refused" in ln]
    assert len(refused) == 1, lines


def test_unpaired_samples_are_bounded_and_counted(ros_single):
    ctx = ros_single
    est = ctx.add(
        SpeedEstimatorNode(context=ctx.context, parameter_overrides=est_params(pair_buffer=50))
    )
    inj = Injector(ctx)
    probe = Probe(ctx)
    assert ctx.spin_until(
        lambda: inj.i.get_subscription_count() > 0 and inj.v.get_subscription_count() > 0, 10.0
    )
    for k in range(300):
        inj.pair(k * 1_000_000, *_good(k), send_v=(k % 3 != 0))
        if k % 20 == 0:
            ctx.spin_for(0.01)
    s = est.session

    def halves() -> int:  # every half accounted for: paired (2 a sample), dropped, pending
        return 2 * s.samples_in + s.pairer.dropped + s.pairer.pending

    # every message taken (under load the diagnostics may report before that)
    assert ctx.spin_until(lambda: halves() >= 500, 10.0)
    ok, seen = _wait_status(ctx, probe, lambda d: "unpaired" in d[1])
    assert ok, seen
    assert s.pairer.pending <= 50
    # 300 currents and 200 voltages: each half paired, dropped or waiting, exactly. Every
    # voltage pairs when its current is still in the bounded buffer (200 of 200 on a quiet
    # machine; under load a voltage may come after its current was dropped: 193 seen in CI)
    assert halves() == 500
    assert 150 <= s.samples_in <= 200


def test_many_nan_samples_raise_error_level(injected):
    ctx, _est, inj, probe = injected
    for k in range(200):
        inj.pair(k * 1_000_000, (math.nan, 0.0), (1.0, 1.0))
    ok, seen = _wait_status(ctx, probe, lambda d: d[0] == 2)
    assert ok, seen[-3:]
    assert "rejected" in next(d for d in seen if d[0] == 2)[1]


def test_stamp_jump_back_resets_once(injected):
    ctx, est, inj, probe = injected
    for k in range(300):
        inj.pair(10_000_000_000 + k * 1_000_000, *_good(k))
    ctx.spin_until(lambda: est.session.samples_in >= 300, 5.0)
    for k in range(300):  # a restart at t = 0
        inj.pair(k * 1_000_000, *_good(k))
    ok, seen = _wait_status(ctx, probe, lambda d: "reset" in d[1])
    assert ok, seen
    assert est.session.resets == 1
    # the first two samples of the new run confirm it (counted as outlier stamps)
    assert est.session.samples_rejected == est.session.stamps_outlier == 2


def test_stale_without_input(ros_single):
    ctx = ros_single
    ctx.add(
        SpeedEstimatorNode(
            context=ctx.context,
            parameter_overrides=est_params(stale_timeout=0.5, diagnostics_period=0.2),
        )
    )
    inj = Injector(ctx)
    probe = Probe(ctx)
    ctx.spin_until(lambda: inj.i.get_subscription_count() > 0, 10.0)
    assert ctx.spin_until(lambda: probe.diag and probe.diag[-1][0] == 3, 3.0)
    assert "waiting for input" in probe.diag[-1][1]
    for k in range(50):
        inj.pair(k * 1_000_000, *_good(k))
    assert ctx.spin_until(lambda: probe.diag and probe.diag[-1][0] != 3, 3.0)
    assert ctx.spin_until(lambda: probe.diag[-1][0] == 3 and "no input" in probe.diag[-1][1], 3.0)


@pytest.mark.parametrize(
    ("name", "value", "fragment"),
    [
        ("motor.L", -1.0, "motor.L"),
        ("motor.n_p", 2.5, "motor.n_p"),
        ("estimator.method", "kalman", "estimator.method"),
        ("estimator.gain", -1.0, "estimator.gain"),
        ("pair_buffer", 0, "pair_buffer"),
        ("not_a_parameter", 1.0, "not_a_parameter"),
    ],
)
def test_invalid_start_parameters_name_the_parameter(ros_single, name, value, fragment):
    with pytest.raises(ParameterError) as exc:
        SpeedEstimatorNode(
            context=ros_single.context, parameter_overrides=[Parameter(name, value=value)]
        )
    assert fragment in str(exc.value) and "\n" not in str(exc.value)


def test_runtime_parameters_refused_or_applied(ros_single):
    ctx = ros_single
    est = ctx.add(SpeedEstimatorNode(context=ctx.context, parameter_overrides=est_params()))
    res = est.set_parameters([Parameter("estimator.gain", value=-5.0)])[0]
    assert not res.successful and "estimator.gain" in res.reason
    res = est.set_parameters([Parameter("motor.L", value=0.0)])[0]
    assert not res.successful and "motor.L" in res.reason
    assert est.get_parameter("estimator.gain").value == 0.0  # 0: automatic
    assert est.set_parameters([Parameter("estimator.gain", value=50.0)])[0].successful
    assert est.session.estimator.params.gain == 50.0
    assert est.set_parameters([Parameter("estimator.method", value="frequency")])[0].successful
    assert est.session.estimator.method == "frequency"


def _recorder_status(ctx) -> tuple[int, str, dict]:
    probe = DiagProbe(ctx)
    assert ctx.spin_until(lambda: any(k.startswith("bag_recorder") for k in probe.last), 20.0)
    name = next(k for k in probe.last if k.startswith("bag_recorder"))
    return (*probe.status[name], probe.last[name])


@pytest.mark.parametrize("slow", [False, True])
def test_recorder_checkpoints_twice_a_period_and_warns_when_one_is_slow(
    ros_single, tmp_path, monkeypatch, slow
):
    """A crash during a checkpoint loses what the one before did not save, so the
    recorder checkpoints every half period; one taking half the period breaks the
    promise and the diagnostics say so."""
    import time

    from sensorless_speed_ros.nodes import bag_recorder as br

    from sensorless_speed_ros import bag as bg

    real = bg.checkpoint
    calls: list[float] = []

    def checkpoint(writer):
        calls.append(time.monotonic())
        if slow and len(calls) > 1:
            time.sleep(0.25)
        return real(writer)

    monkeypatch.setattr(br.bg, "checkpoint", checkpoint)
    ctx = ros_single
    rec = ctx.add(
        br.BagRecorderNode(
            context=ctx.context,
            parameter_overrides=[
                Parameter("output", value=str(tmp_path / "bag")),
                Parameter("checkpoint_period", value=0.4),
                Parameter("topics", value=["motor/current_ab"]),
            ],
        )
    )
    assert ctx.spin_until(lambda: len(calls) >= 5, 20.0)
    started = len(calls)
    level, text, values = _recorder_status(ctx)
    # the writer thread checkpoints: one may still be under way when the status is made
    assert int(values["checkpoints"]) >= started - 1
    slowest = float(values["checkpoint_max_ms"])
    if slow:
        assert level == 1 and "crash may lose more than checkpoint_period" in text, text
        assert slowest >= 250
        # all but the first
        assert int(values["checkpoints_slow"]) >= int(values["checkpoints"]) - 1
    else:
        # half the period: a timer of the whole period would give steps of 0.4 s
        assert np.median(np.diff(calls[1:])) < 0.3, calls
        assert (slowest >= 200) == ("crash may lose" in text), (slowest, text)
    rec.finish()


@pytest.mark.parametrize("sim_time", [False, True])
def test_latency_is_measured_on_the_node_clock(ros_single, sim_time):
    """latency_ms = now - newest stamp, now from /clock under use_sim_time, else the
    system clock (the value rclpy's ROS clock has without /clock)."""
    import time

    from rclpy.time import Time

    ctx = ros_single
    over = est_params()
    if sim_time:
        over.append(Parameter("use_sim_time", value=True))
    est = ctx.add(SpeedEstimatorNode(context=ctx.context, parameter_overrides=over))
    clock = est.get_clock()
    assert clock.ros_time_is_active == sim_time
    base = 1_700_000_000_000_000_000 if sim_time else time.time_ns()
    if sim_time:
        clock.set_ros_time_override(Time(nanoseconds=base + 5_000_000))  # /clock 5 ms on
    t = (base + np.arange(20) * 50_000 - 19 * 50_000) / 1e9  # the newest row at base
    i_ab = np.column_stack((np.cos(t), np.sin(t)))
    est._on_batch(cv.samples_msg(t, 90 * i_ab, 60 * i_ab))
    est._diagnostics()
    lat = float(est.last_status[2]["latency_ms"])
    if sim_time:
        assert lat == pytest.approx(5.0, abs=1e-6)
    else:  # the wall clock moved on since base, by less than the test's run
        assert 0.0 <= lat < 60_000.0


@pytest.mark.parametrize("how", ["queue", "reader"])
def test_recorder_says_every_message_it_did_not_keep(ros_single, tmp_path, how):
    """Losses forced two ways, a writer queue of 50 messages ("queue") or a keep-last
    reader of 5 that takes one message a wake-up ("reader"): what the bag holds plus
    what the recorder says it lost is what was sent, no more, no less."""
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensorless_speed_ros.nodes import bag_recorder as br

    from sensorless_speed_ros import bag as bg

    ctx = ros_single
    over = [
        Parameter("output", value=str(tmp_path / "bag")),
        Parameter("topics", value=["motor/current_ab"]),
        Parameter("checkpoint_period", value=0.0),
    ]
    if how == "queue":
        over.append(Parameter("queue_limit", value=50))
    else:
        over += [Parameter("qos_depth", value=5), Parameter("drain", value=0)]
    rec = ctx.add(br.BagRecorderNode(context=ctx.context, parameter_overrides=over))
    if how == "queue":
        # a writer that cannot keep up: every write takes 1 ms
        real = rec.writer.write

        def slow(conn, ts, raw):
            import time

            time.sleep(0.001)
            real(conn, ts, raw)

        rec.writer.write = slow
    node = ctx.add(rclpy.create_node("burst", context=ctx.context))
    pub = node.create_publisher(
        Vector3Stamped,
        cv.TOPIC_CURRENT,
        QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE
        ),
    )
    assert ctx.spin_until(lambda: pub.get_subscription_count() > 0, 10.0)
    sent = 3000
    for k in range(sent):
        pub.publish(cv.vector3_stamped(10**9 + k * 1_000_000, 1.0, 0.0))
        if k % 500 == 0:
            ctx.spin_until(lambda: False, 0.001)
    last = 10**9 + (sent - 1) * 1_000_000
    counter = rec.loss.counter(cv.TOPIC_CURRENT)
    # a gap is seen by the message after it: wait for the last one (KEEP_LAST 10 at
    # the publisher: the newest always arrives)
    assert ctx.spin_until(lambda: counter._last_seq == sent, 20.0), counter._last_seq
    rec.finish()
    from rosbags.rosbag2 import Reader

    with Reader(tmp_path / "bag") as r:
        stamps = [bg.header_stamp_ns(raw) for _c, _t, raw in r.messages()]
    lost = rec.loss.total
    assert lost > 0, "nothing was lost: the case forced no loss"
    assert len(stamps) + lost == sent, (len(stamps), lost, sent)
    assert stamps == sorted(stamps)
    if how == "reader":  # the reader's newest always arrives; a full queue may drop it
        assert stamps[-1] == last


def test_estimator_counts_gaps_in_the_publication_numbers(ros_single):
    """The estimator reads the same numbers: a gap of 3 is 3 lost, said in its diagnostics."""
    ctx = ros_single
    est = ctx.add(SpeedEstimatorNode(context=ctx.context, parameter_overrides=est_params()))
    for k, seq in enumerate((1, 2, 6, 7, None, 9, 12)):
        est._half("i", cv.vector3_stamped(10**9 + k * 1_000_000, 1.0, 0.0), seq)
    est._diagnostics()
    values = est.last_status[2]
    assert values["messages_lost"] == 3 + 0 + 2  # 3..5, none around the unnumbered 8, 10..11
    assert values[f"lost/{cv.TOPIC_CURRENT}"] == 5


@pytest.mark.parametrize("method", ["flux_pll", "frequency"])
def test_virtual_encoder_publishes_speed_and_the_flux_angle(ros_single, method):
    """estimator/joint_state: velocity = omega_hat; position = the rotor angle for flux_pll
    (against the simulator's true angle, up to the start's pole pitch), none for methods
    without an angle; angle_error_rms in the diagnostics where the truth has a position."""
    import math

    ctx = ros_single
    est = ctx.add(
        SpeedEstimatorNode(
            context=ctx.context,
            parameter_overrides=est_params(**{"estimator.method": method, "joint_name": "axis"}),
        )
    )
    sent: list = []
    real = est.pub_joint.publish

    def record(msg):
        sent.append(
            (cv.stamp_ns(msg.header.stamp), list(msg.name), list(msg.velocity), list(msg.position))
        )
        real(msg)

    est.pub_joint.publish = record
    speeds: list = []
    real_speed = est._publish_speed

    def speed(ns, w, var):
        speeds.append((ns, w))
        real_speed(ns, w, var)

    est._publish_speed = speed
    s = simulate(paper_step(duration=3.0, step_time=2.0), MotorParams(), DriveParams(), 1000.0)
    ns = np.array([cv.sec_to_ns(t) for t in s.t], dtype=np.int64)
    for a in range(0, len(s.t), 100):
        b = min(a + 100, len(s.t))
        est._on_batch(cv.samples_msg(s.t[a:b], s.i_ab[a:b], s.v_ab[a:b]))
        for k in range(a, b, 10):
            est._on_truth(cv.joint_state_msg(int(ns[k]), s.theta[k], s.omega[k], s.tau_e[k]))
    est._diagnostics()
    values = est.last_status[2]
    assert sent and all(m[1] == ["axis"] for m in sent)
    assert [(m[0], m[2][0]) for m in sent] == speeds  # velocity = omega_hat, each estimate
    if method != "flux_pll":
        assert all(m[3] == [] for m in sent) and "angle_error_rms" not in values
        return
    n_p = MotorParams().n_p
    theta = dict(zip(ns.tolist(), s.theta.tolist(), strict=True))
    late = [m for m in sent if m[0] >= cv.sec_to_ns(1.0)]
    err = [math.remainder(n_p * (m[3][0] - theta[m[0]]), 2 * math.pi) / n_p for m in late]
    assert max(abs(e) for e in err) < 0.05, max(abs(e) for e in err)
    rms = float(values["angle_error_rms"])
    assert 0.0 < rms < 0.5  # the start (PLL pulling in) included
    # the position does not wrap: it grows with the rotor's turns
    moved = late[-1][3][0] - late[0][3][0]
    true_moved = theta[late[-1][0]] - theta[late[0][0]]
    assert moved == pytest.approx(true_moved, abs=0.05)
