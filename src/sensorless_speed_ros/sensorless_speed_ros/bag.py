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
    #: one line when the bag was recovered (never closed, cut, damaged), else None
    warning: str | None = None
    #: damaged messages that did not decode (skipped)
    undecodable: int = 0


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

    def __init__(
        self, path: Path, reader: Reader | None = None, recovery=None, why: str = "unfinalised"
    ):
        self.path = path
        self.reader = reader
        self.recovery = recovery
        #: why the index was not used: "metadata" (missing or unreadable),
        #: "index" (the storage file broke the index's reading), "unfinalised"
        self.why = why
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
        """One line for the user when the bag was recovered, else None: what was damaged
        (metadata.yaml, the storage file, the end of the recording) and what it cost."""
        rec = self.recovery
        if rec is None:
            return None
        found = len(rec.messages)
        declared = _declared_messages(self.path)
        of = f" of the {declared} that metadata.yaml declares" if declared else ""
        extra = f"; {'; '.join(rec.notes)}" if rec.notes else ""
        if rec.damaged_records:
            damage = (
                f"damaged storage file {rec.file.name}: stepped over {rec.damaged_records} "
                f"damaged record(s) ({rec.damaged_bytes} bytes)"
            )
            if declared and declared > found:
                damage += f", {declared - found} messages lost"
            head = f"{self.path}: {damage}; read {found} messages{of}"
        elif not rec.finalised or rec.bytes_ignored:
            what = "not finalised" if rec.bytes_ignored == 0 else "not finalised or cut"
            head = (
                f"{self.path}: recording {what} ({rec.storage}): recovered "
                f"{found} complete messages{of}, ignored {rec.bytes_ignored} bytes"
            )
        elif self.why == "index" or declared:
            head = (
                f"{self.path}: the storage file {rec.file.name} does not read through its "
                f"index: read {found} complete messages{of}"
            )
        else:
            head = f"{self.path}: no usable metadata.yaml: read {found} messages from "
            head += rec.file.name
        return f"{head}{extra}; repair it with: bag_reindex {self.path}"

    def close(self) -> None:
        if self.reader is not None:
            self.reader.close()


def _declared_messages(path: Path) -> int | None:
    """The message count a bag's metadata.yaml declares, None when it cannot be read."""
    import yaml

    try:
        info = yaml.safe_load((Path(path) / "metadata.yaml").read_text())
        return int(info["rosbag2_bagfile_information"]["message_count"]) or None
    except Exception:
        return None


def _recovered(path: Path, why: str = "unfinalised") -> BagSource:
    """The bag read from its storage file's complete messages; BagError if none can be."""
    from . import recovery as rc

    try:
        return BagSource(path, None, rc.recover(path), why)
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
        return _recovered(path, "metadata")
    elif meta is not None:
        try:
            rc.storage_file(path)
        except rc.RecoveryError:
            raise BagError(f"{path}: not a rosbag2 bag (no metadata.yaml)") from None
    return _recovered(
        path, "metadata" if meta is not None and not meta.is_file() else "unfinalised"
    )


class IndexBroken(Exception):
    """The bag's index failed part-way through reading: read it again, recovered."""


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
    its complete messages; ``BagSamples.warning`` then says so. The whole
    recording is held in memory: :func:`stream_samples` reads it in chunks.
    """
    stream = stream_samples(path, topics, joint)
    try:
        try:
            return _collect(stream)
        except IndexBroken:
            stream.close()
            stream = stream_samples(path, topics, joint, recovered=True)
            return _collect(stream)
    finally:
        stream.close()


def _collect(stream: SampleStream) -> BagSamples:
    parts: list[tuple] = []
    t_ns, t_w = [], []
    for item in stream.items():
        if item[0] == "truth":
            t_ns.append(item[1])
            t_w.append(item[2])
        else:
            parts.append(item[1:])
    ns, i_ab, v_ab = (np.concatenate(x) for x in zip(*parts))
    if stream.mixed:  # pairs and batches both: one timeline
        order = np.argsort(ns, kind="stable")
        ns, i_ab, v_ab = ns[order], i_ab[order], v_ab[order]
    return BagSamples(
        ns=ns,
        i_ab=i_ab,
        v_ab=v_ab,
        truth_ns=np.concatenate(t_ns) if t_ns else np.zeros(0, np.int64),
        truth_omega=np.concatenate(t_w) if t_w else np.zeros(0),
        **stream.summary(),
    )


def stream_samples(
    path: str | Path,
    topics: dict[str, str] | None = None,
    joint: str | None = None,
    recovered: bool = False,
) -> SampleStream:
    """A bag's measurements and truth in chunks (:class:`SampleStream`); raises BagError.

    As :func:`read_samples` (same topics, roles, pairing, decoding), but
    :meth:`SampleStream.items` hands out the samples and truth chunk by chunk
    in recording order, holding a bounded number of messages at a time.
    ``recovered`` reads the storage file's complete messages without the index
    (after :class:`IndexBroken`).
    """
    path = Path(path)
    source = _recovered(path, "index") if recovered else open_bag(path)
    try:
        return SampleStream(source, path, topics or {}, joint)
    except BaseException:
        source.close()
        raise


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:200]


#: A decoding step takes this many messages, or this many bytes, at most.
CHUNK_MESSAGES = 16384
CHUNK_BYTES = 8 << 20


class SampleStream:
    """The measurement and truth topics of an open bag, read in chunks.

    The topic checks run at construction (BagError for a bag without usable
    topics); :meth:`items` then yields ``("samples", ns, i_ab, v_ab)`` and
    ``("truth", ns, omega)`` in recording order, and :meth:`summary` says what
    was found (counts of unpaired samples, malformed batches, messages...).
    """

    def __init__(self, source: BagSource, path: Path, roles: dict[str, str], joint: str | None):
        self.source_bag = source
        self.path = path
        self.joint = joint
        self.t0 = time.perf_counter()
        self._short: dict[int, str] = {}
        remapped = {bag_name(roles[r]): ROLES[r] for r in roles}
        wanted = {
            bag_name(t): t
            for t in (cv.TOPIC_CURRENT, cv.TOPIC_VOLTAGE, cv.TOPIC_SAMPLES, cv.TOPIC_TRUTH)
            if not any(ROLES[r] == t for r in roles)
        }
        self.conns = []
        self.ignored: list[str] = []
        for c in source.connections:
            short = remapped.get(bag_name(c.topic)) or _match_topic(c.topic, wanted)
            if short is not None and c.msgtype == SUITE_TOPICS[short]:
                self.conns.append(c)
                self._short[c.id] = short
            else:
                self.ignored.append(f"{c.topic} ({c.msgtype})")
        kinds = set(self._short.values())
        for role, topic in roles.items():
            if ROLES[role] not in kinds:
                found = ", ".join(f"{c.topic} ({c.msgtype})" for c in source.connections)
                raise BagError(
                    f"{path}: --topic {role}={topic}: no such topic of type "
                    f"{SUITE_TOPICS[ROLES[role]]} (the bag has {found or 'none'})"
                )
        has_pair = cv.TOPIC_CURRENT in kinds and cv.TOPIC_VOLTAGE in kinds
        if not has_pair and cv.TOPIC_SAMPLES not in kinds:
            if cv.TOPIC_VOLTAGE in kinds and cv.TOPIC_CURRENT not in kinds:
                raise BagError(
                    f"{path}: motor/voltage_ab without motor/current_ab; no usable samples"
                )
            if cv.TOPIC_CURRENT not in kinds:
                raise BagError(
                    f"{path}: no usable topics (needs motor/current_ab + motor/voltage_ab, "
                    f"motor/current_ab alone, or motor/samples_ab; name a foreign stack's with "
                    f"--topic ROLE=TOPIC); found {', '.join(self.ignored) or 'none'}"
                )
        self.kinds = kinds
        # what the decoding does follows the topics that hold messages (a recorder
        # makes every topic it subscribed to, written to or not)
        self.present = {self._short[c.id] for c in self.conns if c.msgcount}
        self.current_only = cv.TOPIC_CURRENT in self.present and not (
            cv.TOPIC_VOLTAGE in self.present or cv.TOPIC_SAMPLES in self.present
        )
        self.total = sum(c.msgcount for c in self.conns)
        self.messages = 0
        self.samples = 0
        self.malformed = 0
        #: messages that did not decode (damaged), skipped
        self.undecodable = 0
        self.zero = {cv.TOPIC_CURRENT: None, cv.TOPIC_VOLTAGE: None}
        self.counts = {cv.TOPIC_CURRENT: 0, cv.TOPIC_VOLTAGE: 0, cv.TOPIC_SAMPLES: 0}
        self.pairer = WindowPairer()
        self._index: int | None = None
        self._kinds_emitted: set[str] = set()
        self.read_s = time.perf_counter() - self.t0

    @property
    def warning_line(self) -> str | None:
        """One line when the bag was recovered or held damaged messages, else None."""
        text = self.source_bag.warning()
        if self.undecodable:
            note = f"{self.undecodable} damaged messages did not decode and were skipped"
            text = f"{text}; {note}" if text else f"{self.path}: {note}"
        return text

    @property
    def mixed(self) -> bool:
        """Pairs and batches both delivered samples (read_samples sorts them by stamp)."""
        return len(self._kinds_emitted) > 1

    @property
    def label(self) -> str:
        if self.current_only:
            return "current only"
        out = []
        if cv.TOPIC_CURRENT in self.present or cv.TOPIC_VOLTAGE in self.present:
            out.append("pairs")
        if cv.TOPIC_SAMPLES in self.present:
            out.append("batches")
        return "+".join(out)

    def items(self):
        """Chunks of samples and truth in recording order (module docstring)."""
        try:
            resumed = time.perf_counter()
            for item in self._items():  # read_s: the time spent here, not the consumer's
                self.read_s += time.perf_counter() - resumed
                yield item
                resumed = time.perf_counter()
            self.read_s += time.perf_counter() - resumed
        except (BagError, IndexBroken):
            raise
        except Exception as exc:
            if self.source_bag.reader is not None:
                raise IndexBroken(_one_line(exc)) from None
            raise BagError(f"{self.path}: corrupt bag: {_one_line(exc)}") from None
        if self.source_bag.reader is not None and self.messages < self.total:
            # the index ended early without an error (a damaged record in a chunk):
            # the file read record by record may hold more
            raise IndexBroken(f"read {self.messages} of the {self.total} indexed messages")
        self._check_end()

    def _items(self):
        pending: dict[str, list] = {}
        size = 0
        for conn, _ts, raw in self.source_bag.messages(connections=self.conns):
            pending.setdefault(self._short[conn.id], []).append(raw)
            self.messages += 1
            size += len(raw)
            if self.messages % CHUNK_MESSAGES == 0 or size >= CHUNK_BYTES:
                yield from self._decode(pending, last=False)
                pending, size = {}, 0
                _progress(self.messages, self.total, self.t0)
        yield from self._decode(pending, last=True)
        _progress(self.total, self.total, self.t0)

    def _decode(self, pending: dict[str, list], last: bool):
        if pending.get(cv.TOPIC_TRUTH):
            raws = pending[cv.TOPIC_TRUTH]
            if self._index is None:
                self._index = _joint_index(_first_names(raws), self.joint, self.path)
            bad = [0]
            yield ("truth", *truth_arrays(raws, self.joint, self.path, self._index, bad))
            self.undecodable += bad[0]
        vec = {}
        for topic in (cv.TOPIC_CURRENT, cv.TOPIC_VOLTAGE):
            raws = pending.get(topic, [])
            ns, xy, zero, bad = _vectors(raws)
            self.undecodable += bad
            self.counts[topic] += ns.shape[0]
            if zero is not None:
                prev = self.zero[topic]
                self.zero[topic] = zero if prev is None else max(prev, zero)
            vec[topic] = (ns, xy)
        if self.current_only:
            ns, xy = vec[cv.TOPIC_CURRENT]
            yield from self._emit("current", ns, xy, np.zeros_like(xy))
        elif cv.TOPIC_CURRENT in self.kinds or cv.TOPIC_VOLTAGE in self.kinds:
            pairs = self.pairer.push(*vec[cv.TOPIC_CURRENT], *vec[cv.TOPIC_VOLTAGE])
            yield from self._emit("pairs", *pairs)
            if last:
                yield from self._emit("pairs", *self.pairer.finish())
        if pending.get(cv.TOPIC_SAMPLES):
            tables = []
            for raw in pending[cv.TOPIC_SAMPLES]:
                try:
                    tables.append(batch_rows(raw))  # views on the messages: no copy yet
                except cv.MalformedMessage:
                    self.malformed += 1
            if tables:
                yield from self._emit("batches", *_fill_columns(tables))

    def _emit(self, kind: str, ns: np.ndarray, i_ab: np.ndarray, v_ab: np.ndarray):
        if ns.shape[0]:
            self._kinds_emitted.add(kind)
            self.samples += ns.shape[0]
            yield "samples", ns, i_ab, v_ab

    def _check_end(self) -> None:
        n_i, n_v = self.counts[cv.TOPIC_CURRENT], self.counts[cv.TOPIC_VOLTAGE]
        if not self.current_only and cv.TOPIC_SAMPLES not in self.present:
            if (n_i or n_v) and (n_i == 0 or n_v == 0):
                have, miss = (
                    ("motor/current_ab", "motor/voltage_ab")
                    if n_i
                    else ("motor/voltage_ab", "motor/current_ab")
                )
                self._fail(
                    f"{self.path}: {have} has messages but {miss} has none; no usable samples"
                )
        if n_i and n_v and self.pairer.paired == 0 and not self.current_only:
            self._fail(f"{self.path}: current and voltage stamps never match; inconsistent pairs")
        if self.samples == 0:
            self._fail(f"{self.path}: the measurement topics hold no usable samples")

    def _fail(self, text: str) -> None:
        rec = self.source_bag.recovery
        if rec is not None:
            text += (
                f" (recording not finalised: {len(rec.messages)} complete messages "
                f"recovered, {rec.bytes_ignored} bytes ignored)"
            )
        raise BagError(text)

    def summary(self) -> dict:
        """What BagSamples says beyond the arrays (after :meth:`items` is exhausted)."""
        return {
            "source": self.label,
            "unpaired": self.pairer.unpaired(
                self.counts[cv.TOPIC_CURRENT], self.counts[cv.TOPIC_VOLTAGE]
            )
            if not self.current_only
            else 0,
            "malformed": self.malformed,
            "ignored_topics": self.ignored,
            "read_s": self.read_s,
            "messages": self.messages,
            "inputs": "current" if self.current_only else "current+voltage",
            "zero_current": self.zero[cv.TOPIC_CURRENT],
            "zero_voltage": self.zero[cv.TOPIC_VOLTAGE],
            "warning": self.warning_line,
            "undecodable": self.undecodable,
        }

    def close(self) -> None:
        self.source_bag.close()


class WindowPairer:
    """Exact-stamp pairing of current and voltage chunks, in the current's order.

    Equal to :func:`pair_in_order` over the whole recording (the k-th current
    with a stamp pairs with the k-th voltage with it) when every partner comes
    within ``window`` messages of the other; a sample that waits longer is
    dropped as unpaired, so memory stays bounded. A pair is handed out once no
    earlier current still waits, which keeps the current's order.
    """

    def __init__(self, window: int = 400_000):
        self.window = window
        self.paired = 0
        self.seen = 0  # messages pushed (both streams)
        e = np.zeros(0, np.int64)
        self._i = (e, np.zeros((0, 2)), e)  # waiting currents: ns, xy, arrival
        self._v = (e, np.zeros((0, 2)), e)

    def push(self, i_ns, i_xy, v_ns, v_xy) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Add chunks of currents and voltages; the pairs that can be handed out."""
        arr_i = self.seen + np.arange(i_ns.shape[0])
        self.seen += i_ns.shape[0]
        arr_v = self.seen + np.arange(v_ns.shape[0])
        self.seen += v_ns.shape[0]
        a = tuple(np.concatenate(x) for x in zip(self._i, (i_ns, i_xy, arr_i)))
        b = tuple(np.concatenate(x) for x in zip(self._v, (v_ns, v_xy, arr_v)))
        return self._match(a, b, final=False)

    def finish(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The pairs still held back, at the end of the recording."""
        return self._match(self._i, self._v, final=True)

    def _match(self, a, b, final: bool):
        ii, vi = pair_in_order(a[0], b[0])
        matched = np.zeros(a[0].shape[0], dtype=bool)
        matched[ii] = True
        waiting = ~matched & (a[2] >= self.seen - self.window)
        hold = a[0].shape[0] if final or not waiting.any() else int(np.argmax(waiting))
        out = ii < hold
        keep_a = np.arange(a[0].shape[0]) >= hold
        keep_a &= matched | waiting
        used_b = np.zeros(b[0].shape[0], dtype=bool)
        used_b[vi] = True
        held_b = np.zeros(b[0].shape[0], dtype=bool)
        held_b[vi[~out]] = True  # partners of held-back currents stay with them
        keep_b = held_b | (~used_b & (b[2] >= self.seen - self.window))
        if final:
            keep_a[:] = False
            keep_b[:] = False
        self._i = tuple(x[keep_a] for x in a)
        self._v = tuple(x[keep_b] for x in b)
        ii, vi = ii[out], vi[out]
        self.paired += ii.shape[0]
        return a[0][ii], a[1][ii], b[1][vi]

    def unpaired(self, n_current: int, n_voltage: int) -> int:
        """Samples of either stream that found no partner (after :meth:`finish`)."""
        return n_current + n_voltage - 2 * self.paired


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


def truth_arrays(
    raws: list,
    joint: str | None,
    path: Path,
    index: int | None = None,
    bad: list[int] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Stamps [ns] and rotor speeds of serialized JointState messages, in their order.

    The rotor's entry is ``index``, else chosen from the first message's names
    (see :func:`_joint_index`); entries without a finite velocity are left out.
    Messages that share one layout (the same length and structure bytes) are
    read in one numpy view; the others are deserialized one by one, and one
    that does not decode is left out (counted in ``bad[0]`` when given).
    """
    n = len(raws)
    ns = np.zeros(n, dtype=np.int64)
    w = np.full(n, np.nan)
    if n == 0:
        return ns, w
    if index is None:
        index = _joint_index(_first_names(raws), joint, path)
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
        try:
            msg = _deserialize_lenient(raws[k], SUITE_TOPICS[cv.TOPIC_TRUTH])
        except Exception:  # damaged: left out, counted
            if bad is not None:
                bad[0] += 1
            continue
        if len(msg.velocity) > index:
            ns[k] = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            w[k] = float(msg.velocity[index])
    keep = np.isfinite(w)
    return ns[keep], w[keep]


def _first_names(raws: list) -> list[str]:
    """The joint names of the first truth message that decodes."""
    for raw in raws:
        try:
            return list(_deserialize_lenient(raw, SUITE_TOPICS[cv.TOPIC_TRUTH]).name)
        except Exception:
            continue
    return []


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


def _vectors(raws: list) -> tuple[np.ndarray, np.ndarray, float | None, int]:
    """Stamps, (alpha, beta), the largest |zero sequence| and the count of undecodable messages.

    CDR layout: 4-byte encapsulation, int32 sec, uint32 nanosec, uint32 length
    of frame_id + its bytes (NUL included), padding to 8, then x, y, z float64.
    Messages of one length share one layout and are decoded in one numpy view
    (the layout of the group's most common structure bytes: a damaged message
    does not set it); the others are decoded one by one, and a message that does
    not decode is left out and counted. A frame_id ending in ``abc`` marks phase
    values, Clarke-transformed.
    """
    n = len(raws)
    ns = np.empty(n, dtype=np.int64)
    xyz = np.empty((n, 3))
    phase = np.zeros(n, dtype=bool)
    good = np.ones(n, dtype=bool)
    lengths = np.fromiter((len(r) for r in raws), dtype=np.int64, count=n)
    slow: list[int] = []
    for length in np.unique(lengths).tolist():
        idx = np.flatnonzero(lengths == length)
        if length < 16 + 8 + 24:
            slow.extend(idx.tolist())
            continue
        buf = _rows_of(raws, idx, int(length))
        head = buf[:, np.r_[0:4, 12:16]]
        keys, inverse, counts = np.unique(head, axis=0, return_inverse=True, return_counts=True)
        ref = keys[int(np.argmax(counts))].tobytes()
        flen = struct.unpack_from("<I", ref, 4)[0]
        off = 16 + flen
        off += (-(off - 4)) % 8  # align to 8 relative to the CDR body
        if ref[:2] != b"\x00\x01" or off + 24 > length:
            slow.extend(idx.tolist())  # unusual encoding: decode one by one
            continue
        same = inverse.reshape(-1) == int(np.argmax(counts))
        rows = buf[same]
        k = idx[same]
        ns[k] = _header_stamps(rows)
        xyz[k] = rows[:, off : off + 24].copy().view("<f8")
        if flen >= 4:  # the last three characters before the NUL
            tail = rows[:, 16 + flen - 4 : 16 + flen - 1]
            phase[k] = np.all(tail == np.frombuffer(b"abc", dtype=np.uint8), axis=1)
        slow.extend(idx[~same].tolist())
    for k in slow:
        try:
            m = TYPESTORE.deserialize_cdr(raws[k], "geometry_msgs/msg/Vector3Stamped")
        except Exception:  # a damaged message: skipped and counted, like a bad sample live
            good[k] = False
            continue
        ns[k] = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        xyz[k] = (m.vector.x, m.vector.y, m.vector.z)
        phase[k] = m.header.frame_id.endswith("abc")
    bad = n - int(good.sum())
    if bad:
        ns, xyz, phase = ns[good], xyz[good], phase[good]
    xy = xyz[:, :2].copy()
    zero_max = None
    if phase.any():
        a, b, z = cv.clarke(xyz[phase, 0], xyz[phase, 1], xyz[phase, 2])
        xy[phase, 0], xy[phase, 1] = a, b
        with np.errstate(invalid="ignore"):
            zero_max = float(np.nanmax(np.abs(z))) if np.isfinite(z).any() else None
    return ns, xy, zero_max, bad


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
