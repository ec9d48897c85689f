"""rosbag2 bags through the ``rosbags`` library: the suite's topics, reading and writing.

Bags are rosbag2 directories (metadata.yaml + .mcap or .db3) with the message
definitions and type hashes of ROS 2 Jazzy, so ``ros2 bag info/play`` read them.
"""

from __future__ import annotations

import os
import struct
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.typesys import Stores, get_typestore

from . import convert as cv

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

#: The suite's topics and their types (DESIGN.md section 4), bag names without "/".
SUITE_TOPICS: dict[str, str] = {
    cv.TOPIC_CURRENT: "geometry_msgs/msg/Vector3Stamped",
    cv.TOPIC_VOLTAGE: "geometry_msgs/msg/Vector3Stamped",
    cv.TOPIC_SAMPLES: "std_msgs/msg/Float64MultiArray",
    cv.TOPIC_TRUTH: "sensor_msgs/msg/JointState",
    cv.TOPIC_SPEED: "geometry_msgs/msg/TwistWithCovarianceStamped",
    cv.TOPIC_REGRESSION: "std_msgs/msg/Float64MultiArray",
    cv.TOPIC_DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    cv.TOPIC_CLOCK: "rosgraph_msgs/msg/Clock",
}


class BagError(Exception):
    """A bag that cannot be used; the message is one line for the user."""


def qos_profile(depth: int = 1000, reliable: bool = True) -> Qos:
    """The QoS the suite's publishers offer, as rosbag2 stores it in metadata."""
    zero = QosTime(0, 0)
    return Qos(
        QosHistory.KEEP_LAST,
        depth,
        QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        QosDurability.VOLATILE,
        zero,
        zero,
        QosLiveliness.AUTOMATIC,
        zero,
        False,
    )


def bag_name(topic: str) -> str:
    """Topic as recorded: absolute name (rosbag2 stores /ns/topic)."""
    return topic if topic.startswith("/") else "/" + topic


def open_writer(path: Path, storage: str = "mcap", compress: bool = False) -> Writer:
    """A new bag at ``path`` (which must not exist)."""
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}.get(storage)
    if plugin is None:
        raise BagError(f"storage must be mcap or sqlite3, got {storage!r}")
    w = Writer(path, version=9, storage_plugin=plugin)
    if compress and plugin == StoragePlugin.MCAP:
        w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    w.open()
    if plugin == StoragePlugin.SQLITE3:
        # Uncommitted pages stay in memory: the file only changes at a commit
        # (a checkpoint), so a crash between commits leaves it consistent.
        w.storage.conn.execute("PRAGMA cache_spill=OFF")
    return w


def add_topic(writer: Writer, topic: str, msgtype: str, depth: int = 1000):
    return writer.add_connection(
        bag_name(topic), msgtype, typestore=TYPESTORE, offered_qos_profiles=[qos_profile(depth)]
    )


# -- stamps of serialized messages -----------------------------------------------------
_HEADER = struct.Struct("<iI")


def header_stamp_ns(raw: bytes | memoryview) -> int:
    """Stamp of a serialized message that starts with std_msgs/Header (CDR little endian)."""
    sec, nsec = _HEADER.unpack_from(raw, 4)
    return sec * 1_000_000_000 + nsec


# -- reading the samples of a bag ----------------------------------------------------
@dataclass
class BagSamples:
    """What speed_validate needs from a bag, as arrays."""

    ns: np.ndarray
    i_ab: np.ndarray
    v_ab: np.ndarray
    truth_ns: np.ndarray
    truth_omega: np.ndarray
    source: str
    unpaired: int = 0
    malformed: int = 0
    ignored_topics: list[str] = field(default_factory=list)
    read_s: float = 0.0
    messages: int = 0
    #: "current+voltage", or "current" for a recording without voltage (v = 0)
    inputs: str = "current+voltage"
    #: largest |zero-sequence| of phase (``*abc``) current and voltage, None if none
    zero_current: float | None = None
    zero_voltage: float | None = None
    #: one line when the bag was recovered (never closed, or cut), else None
    warning: str | None = None


def _progress(done: int, total: int, t0: float) -> None:
    if total <= 0 or not sys.stderr.isatty():
        return
    frac = done / total
    bar = "#" * int(30 * frac)
    sys.stderr.write(
        f"\rreading bag [{bar:<30}] {100 * frac:5.1f} %  {time.perf_counter() - t0:5.1f} s"
    )
    if done >= total:
        sys.stderr.write("\n")
    sys.stderr.flush()


#: Roles of ``--topic ROLE=TOPIC`` and the suite's topic for each.
ROLES = {
    "current": cv.TOPIC_CURRENT,
    "voltage": cv.TOPIC_VOLTAGE,
    "samples": cv.TOPIC_SAMPLES,
    "truth": cv.TOPIC_TRUTH,
}


class BagSource:
    """The messages of a bag: through rosbags' index, or recovered from its storage file.

    ``recovery`` is None for a finalised bag; otherwise it holds what the
    recovery found (see :mod:`.recovery`) and :meth:`warning` says it in one line.
    """

    def __init__(self, path: Path, reader: Reader | None = None, recovery=None):
        self.path = path
        self.reader = reader
        self.recovery = recovery
        if reader is not None:
            self.connections = list(reader.connections)
            self.start_time = reader.start_time if reader.message_count else 0
        else:  # RecoveredTopic has what the readers use of a Connection
            self.connections = list(recovery.topics)
            self.start_time = recovery.messages[0][1] if recovery.messages else 0

    def messages(self, connections=None, start: int | None = None):
        """(connection, bag time [ns], raw) in bag-time order, optionally filtered."""
        if self.reader is not None:
            yield from self.reader.messages(connections=connections, start=start)
            return
        by_id = {c.id: c for c in (connections or self.connections)}
        for cid, ts, raw in self.recovery.messages:
            if cid in by_id and (start is None or ts >= start):
                yield by_id[cid], ts, raw

    def warning(self) -> str | None:
        """One line for the user when the bag was recovered, else None."""
        rec = self.recovery
        if rec is None:
            return None
        extra = f"; {'; '.join(rec.notes)}" if rec.notes else ""
        if rec.finalised and rec.bytes_ignored == 0:
            head = (
                f"{self.path}: no usable metadata.yaml: read {len(rec.messages)} messages "
                f"from {rec.file.name}"
            )
        else:
            what = "not finalised" if rec.bytes_ignored == 0 else "not finalised or cut"
            head = (
                f"{self.path}: recording {what} ({rec.storage}): recovered "
                f"{len(rec.messages)} complete messages, ignored {rec.bytes_ignored} bytes"
            )
        return f"{head}{extra}; repair it with: bag_reindex {self.path}"

    def close(self) -> None:
        if self.reader is not None:
            self.reader.close()


def _recovered(path: Path) -> BagSource:
    """The bag read from its storage file's complete messages; BagError if none can be."""
    from . import recovery as rc

    try:
        return BagSource(path, None, rc.recover(path))
    except rc.RecoveryError as exc:
        raise BagError(str(exc)) from None
    except OSError as exc:
        raise BagError(f"{path}: cannot read: {exc.strerror}") from None


def open_bag(path: str | Path) -> BagSource:
    """Open a bag for reading; an unfinalised or cut one is recovered. Raises BagError."""
    from . import recovery as rc

    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such file or directory")
    meta = path / "metadata.yaml" if path.is_dir() else None
    recover = meta is None or not meta.is_file()
    if not recover:
        try:
            db3 = [p for p in path.iterdir() if p.suffix == ".db3"]
            recover = len(db3) == 1 and rc.db3_unfinalised(db3[0])
        except OSError:
            recover = False
    if not recover:
        reader = Reader(path)
        try:
            reader.open()
            return BagSource(path, reader)
        except Exception as exc:
            first = _one_line(exc)
        try:
            rc.storage_file(path)
        except rc.RecoveryError:
            raise BagError(f"{path}: cannot open bag: {first}") from None
    elif meta is not None:
        try:
            rc.storage_file(path)
        except rc.RecoveryError:
            raise BagError(f"{path}: not a rosbag2 bag (no metadata.yaml)") from None
    return _recovered(path)


def read_samples(
    path: str | Path, topics: dict[str, str] | None = None, joint: str | None = None
) -> BagSamples:
    """Read measurements (pairs or batches) and truth from a bag; raises BagError.

    ``topics`` maps roles (``current``, ``voltage``, ``samples``, ``truth``) to
    the bag's own topic names (a foreign stack's); unmapped roles keep the
    suite's names. ``joint`` names the JointState entry that holds the rotor
    when the truth message carries several. A Vector3Stamped whose frame_id
    ends in ``abc`` holds phase values (Clarke-transformed here, as live).
    A bag that was never closed (a crashed recorder) or was cut is read from
    its complete messages; ``BagSamples.warning`` then says so.
    """
    path = Path(path)
    t0 = time.perf_counter()
    source = open_bag(path)
    try:
        try:
            return _read(source, path, t0, topics or {}, joint)
        except BagError:
            raise
        except Exception as exc:
            if source.reader is None:
                raise BagError(f"{path}: corrupt bag: {_one_line(exc)}") from None
        source.close()
        source = _recovered(path)  # the index broke part-way: read what is complete
        return _read(source, path, t0, topics or {}, joint)
    except BagError:
        raise
    except Exception as exc:
        raise BagError(f"{path}: corrupt or truncated bag: {_one_line(exc)}") from None
    finally:
        source.close()


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:200]


def _read(
    reader: BagSource, path: Path, t0: float, roles: dict[str, str], joint: str | None
) -> BagSamples:
    by_topic: dict[str, list] = {}
    remapped = {bag_name(roles[r]): ROLES[r] for r in roles}
    wanted = {
        bag_name(t): t
        for t in (cv.TOPIC_CURRENT, cv.TOPIC_VOLTAGE, cv.TOPIC_SAMPLES, cv.TOPIC_TRUTH)
        if not any(ROLES[r] == t for r in roles)
    }
    conns = []
    ignored = []
    for c in reader.connections:
        short = remapped.get(bag_name(c.topic)) or _match_topic(c.topic, wanted)
        if short is not None and c.msgtype == SUITE_TOPICS[short]:
            conns.append(c)
            by_topic.setdefault(short, [])
        else:
            ignored.append(f"{c.topic} ({c.msgtype})")
    for role, topic in roles.items():
        if ROLES[role] not in by_topic:
            found = ", ".join(f"{c.topic} ({c.msgtype})" for c in reader.connections)
            raise BagError(
                f"{path}: --topic {role}={topic}: no such topic of type "
                f"{SUITE_TOPICS[ROLES[role]]} (the bag has {found or 'none'})"
            )
    has_pair = cv.TOPIC_CURRENT in by_topic and cv.TOPIC_VOLTAGE in by_topic
    if not has_pair and cv.TOPIC_SAMPLES not in by_topic:
        if cv.TOPIC_VOLTAGE in by_topic and cv.TOPIC_CURRENT not in by_topic:
            raise BagError(f"{path}: motor/voltage_ab without motor/current_ab; no usable samples")
        if cv.TOPIC_CURRENT not in by_topic:
            raise BagError(
                f"{path}: no usable topics (needs motor/current_ab + motor/voltage_ab, "
                f"motor/current_ab alone, or motor/samples_ab; name a foreign stack's with "
                f"--topic ROLE=TOPIC); found {', '.join(ignored) or 'none'}"
            )
    total = sum(c.msgcount for c in conns)
    done = 0
    for conn, _ts, raw in reader.messages(connections=conns):
        by_topic[remapped.get(bag_name(conn.topic)) or _match_topic(conn.topic, wanted)].append(raw)
        done += 1
        if done % 20000 == 0:
            _progress(done, total, t0)
    _progress(total, total, t0)
    try:
        out = _decode(by_topic, path, joint)
    except BagError as exc:
        if reader.recovery is None:
            raise
        rec = reader.recovery
        raise BagError(
            f"{exc} (recording not finalised: {len(rec.messages)} complete messages "
            f"recovered, {rec.bytes_ignored} bytes ignored)"
        ) from None
    out.warning = reader.warning()
    out.ignored_topics = ignored
    out.messages = done
    out.read_s = time.perf_counter() - t0
    return out


def _match_topic(name: str, wanted: dict[str, str]) -> str | None:
    # Exact suite topic, or the same under a namespace (/ns/motor/current_ab).
    for full, short in wanted.items():
        if name == full or name.endswith(full):
            return short
    return None


def _occurrence(ns: np.ndarray) -> np.ndarray:
    """For each stamp, how many times the same stamp came before it (0, 1, ...)."""
    order = np.argsort(ns, kind="stable")
    s = ns[order]
    new = np.ones(s.shape[0], dtype=bool)
    new[1:] = s[1:] != s[:-1]
    starts = np.flatnonzero(new)
    group = np.cumsum(new) - 1
    occ = np.empty(ns.shape[0], dtype=np.int64)
    occ[order] = np.arange(s.shape[0]) - starts[group]
    return occ


def pair_in_order(i_ns: np.ndarray, v_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices (into current, voltage) of the exact-stamp pairs, in recording order.

    The k-th current with a stamp pairs with the k-th voltage with that stamp,
    so a recording whose stamps restart (a simulation restart, a looped
    playback) keeps both runs, each in the order it was recorded.
    """
    key = np.dtype([("ns", "i8"), ("k", "i8")])
    a = np.empty(i_ns.shape[0], key)
    b = np.empty(v_ns.shape[0], key)
    a["ns"], a["k"] = i_ns, _occurrence(i_ns)
    b["ns"], b["k"] = v_ns, _occurrence(v_ns)
    _, ii, vi = np.intersect1d(a, b, assume_unique=True, return_indices=True)
    order = np.argsort(ii, kind="stable")
    return ii[order], vi[order]


def _decode(by_topic: dict[str, list], path: Path, joint: str | None = None) -> BagSamples:
    malformed = 0
    parts_ns, parts_i, parts_v = [], [], []
    source = []
    unpaired = 0
    inputs = "current+voltage"
    zero_i = zero_v = None
    if (
        by_topic.get(cv.TOPIC_CURRENT)
        and not by_topic.get(cv.TOPIC_VOLTAGE)
        and not by_topic.get(cv.TOPIC_SAMPLES)
    ):
        # a drive that publishes no voltage: the current alone (v = 0), in order
        i_ns, i_xy, zero_i = _vectors(by_topic[cv.TOPIC_CURRENT])
        parts_ns.append(i_ns)
        parts_i.append(i_xy)
        parts_v.append(np.zeros_like(i_xy))
        source.append("current only")
        inputs = "current"
    elif by_topic.get(cv.TOPIC_CURRENT) or by_topic.get(cv.TOPIC_VOLTAGE):
        i_ns, i_xy, zero_i = _vectors(by_topic.get(cv.TOPIC_CURRENT, []))
        v_ns, v_xy, zero_v = _vectors(by_topic.get(cv.TOPIC_VOLTAGE, []))
        # Exact-stamp pairing, as the live node does, in recording order.
        ii, vi = pair_in_order(i_ns, v_ns)
        common = i_ns[ii]
        unpaired = (i_ns.shape[0] - ii.shape[0]) + (v_ns.shape[0] - vi.shape[0])
        if not by_topic.get(cv.TOPIC_SAMPLES) and (i_ns.shape[0] == 0 or v_ns.shape[0] == 0):
            have, miss = (
                ("motor/current_ab", "motor/voltage_ab")
                if i_ns.shape[0]
                else ("motor/voltage_ab", "motor/current_ab")
            )
            raise BagError(f"{path}: {have} has messages but {miss} has none; no usable samples")
        if i_ns.shape[0] and v_ns.shape[0] and common.shape[0] == 0:
            raise BagError(f"{path}: current and voltage stamps never match; inconsistent pairs")
        parts_ns.append(common)
        parts_i.append(i_xy[ii])
        parts_v.append(v_xy[vi])
        source.append("pairs")
    if by_topic.get(cv.TOPIC_SAMPLES):
        tables = []
        for raw in by_topic[cv.TOPIC_SAMPLES]:
            try:
                tables.append(batch_rows(raw))  # views on the messages: no copy yet
            except cv.MalformedMessage:
                malformed += 1
        if tables:
            ns_b, i_b, v_b = _fill_columns(tables)
            parts_ns.append(ns_b)
            parts_i.append(i_b)
            parts_v.append(v_b)
        source.append("batches")
    ns = np.concatenate(parts_ns) if parts_ns else np.zeros(0, np.int64)
    i_ab = np.concatenate(parts_i) if parts_i else np.zeros((0, 2))
    v_ab = np.concatenate(parts_v) if parts_v else np.zeros((0, 2))
    if len(source) > 1:  # pairs and batches both: one timeline
        order = np.argsort(ns, kind="stable")
        ns, i_ab, v_ab = ns[order], i_ab[order], v_ab[order]
    if ns.shape[0] == 0:
        raise BagError(f"{path}: the measurement topics hold no usable samples")
    t_ns, t_w = truth_arrays(by_topic.get(cv.TOPIC_TRUTH, []), joint, path)
    return BagSamples(
        ns=ns,
        i_ab=i_ab,
        v_ab=v_ab,
        truth_ns=t_ns,
        truth_omega=t_w,
        source="+".join(source),
        unpaired=unpaired,
        malformed=malformed,
        inputs=inputs,
        zero_current=zero_i,
        zero_voltage=zero_v,
    )


def _rows_of(raws: list, idx: np.ndarray, length: int) -> np.ndarray:
    """The serialized messages raws[idx], all ``length`` bytes long, as uint8 rows."""
    buf = np.frombuffer(b"".join(bytes(raws[k]) for k in idx), dtype=np.uint8)
    return buf.reshape(idx.shape[0], length)


def _header_stamps(rows: np.ndarray) -> np.ndarray:
    """Stamps [ns] of CDR rows that start with std_msgs/Header (as header_stamp_ns)."""
    sec = rows[:, 4:8].copy().view("<i4")[:, 0].astype(np.int64)
    nsec = rows[:, 8:12].copy().view("<u4")[:, 0].astype(np.int64)
    return sec * 1_000_000_000 + nsec


def _joint_layout(raw: bytes) -> tuple[np.ndarray, int, int] | None:
    """Where a serialized JointState keeps what fixes its layout, and its velocities.

    Returns (indices of the structure bytes: encapsulation, frame_id, names and
    the sequence counts; offset of velocity[0]; number of velocities), or None
    for an encoding this reader does not take apart. Messages whose structure
    bytes equal share every offset (padding bytes, which writers leave
    uninitialised, are not part of the structure).
    """
    if len(raw) < 16 or raw[:2] != b"\x00\x01":
        return None
    ranges = [(0, 4)]
    try:
        (flen,) = _U32.unpack_from(raw, 12)
        ranges.append((12, 16 + flen))
        pos = 16 + flen
        pos += -pos % 4
        (names,) = _U32.unpack_from(raw, pos)
        ranges.append((pos, pos + 4))
        pos += 4
        for _ in range(names):
            pos += -pos % 4
            (ln,) = _U32.unpack_from(raw, pos)
            ranges.append((pos, pos + 4 + ln))
            pos += 4 + ln
        pos += -pos % 4
        (n_pos,) = _U32.unpack_from(raw, pos)
        ranges.append((pos, pos + 4))
        pos += 4
        pos += (-(pos - 4) % 8 if n_pos else 0) + 8 * n_pos
        pos += -pos % 4
        (n_vel,) = _U32.unpack_from(raw, pos)
        ranges.append((pos, pos + 4))
        pos += 4
        pos += -(pos - 4) % 8 if n_vel else 0
        if pos + 8 * n_vel > len(raw):
            return None
    except struct.error:
        return None
    idx = np.concatenate([np.arange(a, b) for a, b in ranges])
    if idx.shape[0] and idx.max() >= len(raw):
        return None
    return idx, pos, n_vel


def truth_arrays(raws: list, joint: str | None, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Stamps [ns] and rotor speeds of serialized JointState messages, in their order.

    The rotor's entry is chosen from the first message's names (see
    :func:`_joint_index`); entries without a finite velocity are left out.
    Messages that share one layout (the same length and structure bytes) are
    read in one numpy view; the others are deserialized one by one.
    """
    n = len(raws)
    ns = np.zeros(n, dtype=np.int64)
    w = np.full(n, np.nan)
    if n == 0:
        return ns, w
    first = _deserialize_lenient(raws[0], SUITE_TOPICS[cv.TOPIC_TRUTH])
    index = _joint_index(list(first.name), joint, path)
    lengths = np.fromiter((len(r) for r in raws), dtype=np.int64, count=n)
    slow: list[int] = []
    for length in np.unique(lengths).tolist():
        idx = np.flatnonzero(lengths == length)
        ref = bytes(raws[idx[0]])
        lay = _joint_layout(ref)
        if lay is None or index >= lay[2]:
            slow.extend(idx.tolist())
            continue
        structure, v_data, _ = lay
        buf = _rows_of(raws, idx, length)
        same = np.all(buf[:, structure] == buf[0, structure], axis=1)
        rows = buf[same]
        k = idx[same]
        ns[k] = _header_stamps(rows)
        off = v_data + 8 * index
        w[k] = rows[:, off : off + 8].copy().view("<f8")[:, 0]
        slow.extend(idx[~same].tolist())
    for k in slow:
        msg = _deserialize_lenient(raws[k], SUITE_TOPICS[cv.TOPIC_TRUTH])
        if len(msg.velocity) > index:
            ns[k] = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            w[k] = float(msg.velocity[index])
    keep = np.isfinite(w)
    return ns[keep], w[keep]


def _deserialize_lenient(raw, msgtype: str):
    """CDR -> message; tolerates the end padding some writers add after the last field.

    (rclpy leaves up to 15 bytes after a JointState's empty ``effort``; rosbags
    then reports a size mismatch although every field is there.)
    """
    try:
        return TYPESTORE.deserialize_cdr(raw, msgtype)
    except Exception:
        data = bytes(raw)
        for cut in range(1, 16):
            try:
                return TYPESTORE.deserialize_cdr(data[:-cut], msgtype)
            except Exception:
                continue
        raise


def _joint_index(names: list[str], joint: str | None, path: Path) -> int:
    """Which JointState entry is the rotor: ``joint``, the only one, or "rotor"."""
    if joint is not None:
        if joint not in names:
            raise BagError(f"{path}: --joint {joint}: the JointState holds {', '.join(names)}")
        return names.index(joint)
    if len(names) <= 1:
        return 0
    if "rotor" in names:
        return names.index("rotor")
    raise BagError(
        f"{path}: the JointState holds several joints ({', '.join(names)}); "
        "name the rotor's with --joint NAME"
    )


_U32 = struct.Struct("<I")


def _fill_columns(tables: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stamps [ns], currents and voltages of batch tables, each output written once.

    Stamps as :func:`~sensorless_speed_ros.convert.rows_to_ns` (a time that
    cannot be a stamp gets 0, which the session rejects as out of order).
    """
    n = sum(t.shape[0] for t in tables)
    ns = np.empty(n, dtype=np.int64)
    i_ab = np.empty((n, 2))
    v_ab = np.empty((n, 2))
    a = 0
    for tab in tables:
        b = a + tab.shape[0]
        x = tab[:, 0] * 1e9
        np.round(x, out=x)
        if not (b == a or float(np.abs(x).max()) <= 4e18):  # NaN fails too
            x = cv.rows_to_ns(tab[:, 0])[0]
        ns[a:b] = x
        i_ab[a:b] = tab[:, 1:3]
        v_ab[a:b] = tab[:, 3:5]
        a = b
    return ns, i_ab, v_ab


def batch_rows(raw: bytes | memoryview) -> np.ndarray:
    """A serialized motor/samples_ab -> (n, 5) rows: a view on the CDR buffer, no copy.

    Float64MultiArray in CDR (little endian): uint32 number of dimensions, each
    a string label (uint32 length with its NUL, the bytes) and uint32 size and
    stride, uint32 data_offset, uint32 number of values aligned to 4, then the
    float64 values aligned to 8 (alignment counted from the end of the 4-byte
    encapsulation header). The layout gets the live node's checks
    (:func:`~sensorless_speed_ros.convert.parse_table`); anything else,
    including a cut or big-endian message, raises MalformedMessage.
    """
    buf = memoryview(raw)
    if len(buf) < 8 or bytes(buf[:2]) != b"\x00\x01":
        raise cv.MalformedMessage("not a little-endian CDR message")
    try:
        pos = 4
        (ndim,) = _U32.unpack_from(buf, pos)
        pos += 4
        if ndim != 2:
            raise cv.MalformedMessage(f"layout must have 2 dimensions, has {ndim}")
        dims = []
        for _ in range(2):
            pos += -pos % 4
            (ln,) = _U32.unpack_from(buf, pos)
            pos += 4 + ln
            pos += -pos % 4
            dims.append(struct.unpack_from("<II", buf, pos))
            pos += 8
        off, count = struct.unpack_from("<II", buf, pos)
        pos += 8
    except struct.error:
        raise cv.MalformedMessage("message cut inside its layout") from None
    pos += -(pos - 4) % 8
    (n, n_stride), (c, c_stride) = dims
    if c != 5 or c_stride != c or n_stride != n * c:
        raise cv.MalformedMessage("bad layout")
    if pos + 8 * count > len(buf):
        raise cv.MalformedMessage("data beyond the end of the message")
    if count < off + n * c:
        raise cv.MalformedMessage("short data")
    return np.frombuffer(buf, "<f8", n * c, pos + 8 * off).reshape(n, c)


def _vectors(raws: list) -> tuple[np.ndarray, np.ndarray, float | None]:
    """Stamps, (alpha, beta) and the largest |zero sequence| of Vector3Stamped messages.

    CDR layout: 4-byte encapsulation, int32 sec, uint32 nanosec, uint32 length
    of frame_id + its bytes (NUL included), padding to 8, then x, y, z float64.
    Messages of one length share one layout and are decoded in one numpy view;
    a frame_id ending in ``abc`` marks phase values, Clarke-transformed.
    """
    n = len(raws)
    ns = np.empty(n, dtype=np.int64)
    xyz = np.empty((n, 3))
    phase = np.zeros(n, dtype=bool)
    lengths = np.fromiter((len(r) for r in raws), dtype=np.int64, count=n)
    for length in np.unique(lengths):
        idx = np.flatnonzero(lengths == length)
        first = bytes(raws[idx[0]])
        flen = struct.unpack_from("<I", first, 12)[0]
        off = 16 + flen
        off += (-(off - 4)) % 8  # align to 8 relative to the CDR body
        if first[:2] not in (b"\x00\x01",) or off + 24 > length:
            for k in idx:  # unusual encoding: decode one by one
                m = TYPESTORE.deserialize_cdr(raws[k], "geometry_msgs/msg/Vector3Stamped")
                ns[k] = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                xyz[k] = (m.vector.x, m.vector.y, m.vector.z)
                phase[k] = m.header.frame_id.endswith("abc")
            continue
        buf = _rows_of(raws, idx, int(length))
        ns[idx] = _header_stamps(buf)
        xyz[idx] = buf[:, off : off + 24].copy().view("<f8")
        if flen >= 4:  # the last three characters before the NUL
            tail = buf[:, 16 + flen - 4 : 16 + flen - 1]
            phase[idx] = np.all(tail == np.frombuffer(b"abc", dtype=np.uint8), axis=1)
    xy = xyz[:, :2].copy()
    zero_max = None
    if phase.any():
        a, b, z = cv.clarke(xyz[phase, 0], xyz[phase, 1], xyz[phase, 2])
        xy[phase, 0], xy[phase, 1] = a, b
        with np.errstate(invalid="ignore"):
            zero_max = float(np.nanmax(np.abs(z))) if np.isfinite(z).any() else None
    return ns, xy, zero_max


def checkpoint(writer: Writer) -> bool:
    """Make what was written so far survive a crash (SIGKILL, power loss).

    mcap storage: close the pending chunk (or, before the first message, put
    the schema and channel records into the data section), flush and fsync the
    file: a file cut after this point keeps every message written so far as
    complete chunks. sqlite3 storage: commit the open transaction. Both then
    write metadata.yaml for the messages so far (atomically, by rename, then
    fsync), so that the directory is a bag from the first checkpoint on.
    Returns False for a storage it does not know (nothing done).
    """
    from io import BytesIO

    from rosbags.rosbag2.storage_mcap import McapWriter
    from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer

    storage = writer.storage
    if isinstance(storage, Sqlite3Writer):
        storage.conn.commit()
        ident = "sqlite3"
    elif isinstance(storage, McapWriter):
        if storage.chunk.msgs:
            storage.close_chunk()
        elif storage.chunk.bio.tell():
            # schemas and channels only: as plain records, not as an empty chunk
            storage.bio.write(storage.chunk.bio.getbuffer())
            storage.chunk.bio = BytesIO()
        storage.bio.flush()
        os.fsync(storage.bio.fileno())
        ident = "mcap"
    else:
        return False
    _write_metadata(writer, ident, storage.path.name)
    return True


def _write_metadata(writer: Writer, ident: str, filename: str) -> None:
    from io import StringIO

    from rosbags.interfaces import ConnectionExtRosbag2
    from rosbags.rosbag2.metadata import dump_qos_v9
    from ruamel.yaml import YAML

    count = sum(writer.counts.values())
    start = writer.min_timestamp if count else 0
    duration = max(0, writer.max_timestamp - writer.min_timestamp) if count else 0
    info = {
        "version": writer.version,
        "storage_identifier": ident,
        "relative_file_paths": [filename],
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": c.topic,
                    "type": c.msgtype,
                    "serialization_format": c.ext.serialization_format,
                    "offered_qos_profiles": dump_qos_v9(c.ext.offered_qos_profiles),
                    "type_description_hash": c.digest,
                },
                "message_count": writer.counts[c.id],
            }
            for c in writer.connections
            if isinstance(c.ext, ConnectionExtRosbag2)
        ],
        "compression_format": "",
        "compression_mode": "",
        "files": [
            {
                "path": filename,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": count,
            }
        ],
        "custom_data": None,
        "ros_distro": "rosbags",
    }
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    text = StringIO()
    yaml.dump({"rosbag2_bagfile_information": info}, text)
    tmp = writer.metapath.with_suffix(".yaml.tmp")
    with open(tmp, "w", encoding="utf8") as f:
        f.write(text.getvalue())
        f.flush()
        os.fsync(f.fileno())
    tmp.replace(writer.metapath)
    _fsync(writer.metapath.parent)


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_dir(path: Path) -> None:
    """fsync a bag directory's files and the directory (after a close: power-loss safe)."""
    for p in [*Path(path).iterdir(), Path(path)]:
        _fsync(p)
