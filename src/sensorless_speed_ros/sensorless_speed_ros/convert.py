"""Messages <-> arrays: the only module that knows the topic layout (DESIGN.md section 4).

Stamps are carried as integer nanoseconds and turned into seconds by one
rule, ``ns / 1e9``, everywhere (live nodes, bags, offline validation), so the
same samples give bit-identical times and therefore identical estimates.
"""

from __future__ import annotations

import array
import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistWithCovarianceStamped, Vector3Stamped
from sensor_msgs.msg import JointState
from sensorless_speed.frames import clarke
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

#: Relative topic names (namespaces and remaps apply).
TOPIC_CURRENT = "motor/current_ab"
TOPIC_VOLTAGE = "motor/voltage_ab"
TOPIC_SAMPLES = "motor/samples_ab"
TOPIC_TRUTH = "motor/joint_state"
#: The drive's encoder (motor_sim's simulated one), and what the encoder guard publishes.
TOPIC_ENCODER = "encoder/joint_state"
TOPIC_JOINT_STATES = "joint_states"
TOPIC_SPEED = "estimator/speed"
TOPIC_REGRESSION = "estimator/regression"
TOPIC_JOINT_ESTIMATE = "estimator/joint_state"
TOPIC_MOTOR_MODEL = "estimator/motor_model"
TOPIC_DIAGNOSTICS = "diagnostics"
TOPIC_CLOCK = "/clock"

FRAME_AB = "stator_ab"
SAMPLE_CHANNELS = ("t", "i_alpha", "i_beta", "v_alpha", "v_beta")
REGRESSION_CHANNELS = ("t", "psi", "phi", "omega_hat", "error")


class MalformedMessage(ValueError):
    """A message whose layout does not follow the contract."""


def ns_to_sec(ns: int | np.ndarray) -> float | np.ndarray:
    """Stamp [ns] -> time [s] (the one conversion rule)."""
    return ns / 1e9


def sec_to_ns(t: float) -> int:
    """Time [s] -> stamp [ns], rounded to the nearest nanosecond."""
    return round(t * 1e9)


def stamp_ns(stamp: Time) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def time_msg(ns: int) -> Time:
    """Integer nanoseconds -> builtin_interfaces/Time (sec may be negative)."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nsec)


def vector_to_ab(frame: str, x: float, y: float, z: float) -> tuple[float, float, float | None]:
    """(alpha, beta, zero-sequence or None) of a Vector3Stamped's x, y, z.

    A frame_id ending in ``abc`` (``stator_abc``) carries phase values a, b, c,
    converted by the amplitude-invariant Clarke transform
    (:func:`sensorless_speed.frames.clarke`); any other (``stator_ab``, empty)
    carries alpha, beta.
    """
    if frame.endswith("abc"):
        return clarke(x, y, z)
    return x, y, None


def vector3_stamped(ns: int, x: float, y: float, frame: str = FRAME_AB) -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.header.stamp = time_msg(ns)
    msg.header.frame_id = frame
    msg.vector.x = float(x)
    msg.vector.y = float(y)
    return msg


def samples_msg(t: np.ndarray, i_ab: np.ndarray, v_ab: np.ndarray) -> Float64MultiArray:
    """Batch of samples -> motor/samples_ab (rows t, i_alpha, i_beta, v_alpha, v_beta)."""
    rows = np.column_stack((t, i_ab, v_ab)).astype(np.float64, copy=False)
    return _table_msg(rows, "sample", "channel")


def regression_msg(rows: np.ndarray) -> Float64MultiArray:
    """Rows (t, psi, phi, omega_hat, error-or-NaN) -> estimator/regression."""
    return _table_msg(np.asarray(rows, dtype=np.float64), "sample", "channel")


def _table_msg(rows: np.ndarray, row_label: str, col_label: str) -> Float64MultiArray:
    n, c = rows.shape
    msg = Float64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(label=row_label, size=n, stride=n * c),
        MultiArrayDimension(label=col_label, size=c, stride=c),
    ]
    msg.layout.data_offset = 0
    msg.data = array.array("d", np.ascontiguousarray(rows).tobytes())
    return msg


def parse_samples(msg: Float64MultiArray) -> np.ndarray:
    """motor/samples_ab -> array (n, 5); raises MalformedMessage on a bad layout."""
    return parse_table(msg, len(SAMPLE_CHANNELS))


def parse_table(msg: Float64MultiArray, channels: int) -> np.ndarray:
    """A (rows x channels) Float64MultiArray -> array; checks the layout strictly."""
    dims = msg.layout.dim
    if len(dims) != 2:
        raise MalformedMessage(f"layout must have 2 dimensions, has {len(dims)}")
    n, c = dims[0].size, dims[1].size
    if c != channels:
        raise MalformedMessage(f"layout must have {channels} channels, has {c}")
    if dims[1].stride != c or dims[0].stride != n * c:
        raise MalformedMessage(
            f"strides must be ({n * c}, {c}), are ({dims[0].stride}, {dims[1].stride})"
        )
    off = msg.layout.data_offset
    data = np.frombuffer(msg.data, dtype=np.float64) if len(msg.data) else np.empty(0)
    if data.shape[0] < off + n * c:
        raise MalformedMessage(f"data holds {data.shape[0]} values, layout needs {off + n * c}")
    return data[off : off + n * c].reshape(n, c)


def speed_msg(
    ns: int,
    omega_hat: float,
    variance: float,
    frame: str = "rotor",
    reuse: TwistWithCovarianceStamped | None = None,
) -> TwistWithCovarianceStamped:
    """omega_hat [rad/s] and its variance -> estimator/speed.

    ``reuse``, a message this function made before with the same frame, is
    filled again instead of building a new one (publish serializes at once,
    so a publisher may hand the same object out each time; a fresh message
    costs about as much as the estimation of a small batch).
    """
    var = float(variance) if math.isfinite(variance) else -1.0
    if reuse is not None:
        sec, nsec = divmod(int(ns), 1_000_000_000)
        reuse.header.stamp.sec = sec
        reuse.header.stamp.nanosec = nsec
        reuse.twist.twist.angular.z = float(omega_hat)
        reuse.twist.covariance[35] = var
        return reuse
    msg = TwistWithCovarianceStamped()
    msg.header.stamp = time_msg(ns)
    msg.header.frame_id = frame
    msg.twist.twist.angular.z = float(omega_hat)
    cov = [0.0] * 36
    cov[35] = var
    msg.twist.covariance = cov
    return msg


def joint_state_msg(ns: int, theta: float, omega: float, tau_e: float) -> JointState:
    """Truth -> motor/joint_state (name rotor; position, velocity, effort)."""
    msg = JointState()
    msg.header.stamp = time_msg(ns)
    msg.name = ["rotor"]
    msg.position = [float(theta)]
    msg.velocity = [float(omega)]
    msg.effort = [float(tau_e)]
    return msg


def encoder_msg(
    ns: int, name: str, omega_hat: float, position: float | None, reuse: JointState | None = None
) -> JointState:
    """The virtual encoder -> estimator/joint_state: one joint, velocity omega_hat [rad/s],
    position [rad, mechanical] where the method has one, else no position."""
    msg = reuse if reuse is not None else JointState()
    sec, nsec = divmod(int(ns), 1_000_000_000)
    msg.header.stamp.sec = sec
    msg.header.stamp.nanosec = nsec
    if reuse is None:
        msg.name = [name]
    msg.velocity = [float(omega_hat)]
    msg.position = [] if position is None else [float(position)]
    return msg


def encoder_reading_msg(ns: int, position: float, velocity: float, name: str = "rotor"):
    """An encoder reading -> encoder/joint_state (one joint; NaN position: disconnected)."""
    msg = JointState()
    msg.header.stamp = time_msg(ns)
    msg.name = [name]
    msg.position = [float(position)]
    msg.velocity = [float(velocity)]
    return msg


def _rotor_value(msg: JointState, values) -> float | None:
    """The finite entry of ``values`` that belongs to the joint "rotor" (or the only one)."""
    names = list(msg.name)
    idx = names.index("rotor") if "rotor" in names else (0 if len(names) <= 1 else None)
    if idx is None or len(values) <= idx:
        return None
    x = float(values[idx])
    return x if math.isfinite(x) else None


def parse_truth_position(msg: JointState) -> float | None:
    """motor/joint_state -> the rotor's position [rad], None where it has none."""
    return _rotor_value(msg, msg.position)


def parse_truth(msg: JointState) -> float | None:
    """motor/joint_state -> omega [rad/s] of the joint "rotor" (or the only one)."""
    return _rotor_value(msg, msg.velocity)


#: Batches of at most this many rows convert their stamps in plain floats.
SMALL_BATCH = 64


def rows_to_ns(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Batch t column [s] -> (integer ns, bad mask); exact for stamps written as ns / 1e9.

    Times that are not finite or beyond +-4e9 s (126 years) are bad: they get
    stamp 0 and the caller rejects their samples.
    """
    t = np.asarray(t, dtype=np.float64)
    n = t.shape[0]
    if n <= SMALL_BATCH:
        # a live batch: plain floats cost a few numpy calls less; Python's round()
        # rounds half to even as np.round does, on the same product
        vals = t.tolist()
        if all(map((4e9).__ge__, map(abs, vals))):  # NaN fails
            return np.array([round(x * 1e9) for x in vals], dtype=np.int64), np.zeros(n, bool)
    if n and float(np.abs(t).max()) <= 4e9:
        # the common case, every time sane (NaN fails the test): no errstate, whose
        # context costs more than the rest for a small batch
        ns = t * 1e9
        np.round(ns, out=ns)
        return ns.astype(np.int64), np.zeros(ns.shape[0], dtype=bool)
    with np.errstate(all="ignore"):
        ns = t * 1e9
        np.round(ns, out=ns)
        bad = ~(np.abs(ns) <= 4e18)
    return np.where(bad, 0.0, ns).astype(np.int64), bad
