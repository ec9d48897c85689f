"""Reading bags: open (indexed or recovered), stream the samples and truth in chunks."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Reader

from .. import convert as cv
from ..inputs import INPUT_TOPICS, INPUTS, ROLES
from . import cdr
from . import recovery as rc
from .cdr import (
    _fill_columns,
    _first_names,
    _joint_index,
)
from .pairing import WindowPairer
from .topics import SUITE_TOPICS, BagError, bag_name

#: role -> the decoder of its serialized messages, as the input seam names it
_DECODE = {role: getattr(cdr, t.bag) for role, t in INPUTS.items()}


@dataclass
class BagSamples:
    """What speed_validate needs from a bag, as arrays."""

    ns: np.ndarray
    i_ab: np.ndarray
    v_ab: np.ndarray
    truth_ns: np.ndarray
    truth_omega: np.ndarray
    source: str
    #: the rotor's position [rad] at truth_ns (NaN where the truth has none)
    truth_theta: np.ndarray | None = None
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

    @cached_property
    def declared(self) -> int | None:
        """The message count metadata.yaml declares (read once), None when unreadable."""
        return _declared_messages(self.path)

    def warning(self) -> str | None:
        """One line for the user when the bag was recovered, else None: what was damaged
        (metadata.yaml, the storage file, the end of the recording) and what it cost."""
        rec = self.recovery
        if rec is None:
            return None
        found = len(rec.messages)
        declared = self.declared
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

    try:
        return BagSource(path, None, rc.recover(path), why)
    except rc.RecoveryError as exc:
        raise BagError(str(exc)) from None
    except OSError as exc:
        raise BagError(f"{path}: cannot read: {exc.strerror}") from None


def open_bag(path: str | Path) -> BagSource:
    """Open a bag for reading; an unfinalised or cut one is recovered. Raises BagError."""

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
    t_ns, t_w, t_th = [], [], []
    for item in stream.items():
        if item[0] == "truth":
            t_ns.append(item[1])
            t_w.append(item[2])
            t_th.append(item[3])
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
        truth_theta=np.concatenate(t_th) if t_th else np.zeros(0),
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
        wanted = {bag_name(t): t for t in INPUT_TOPICS if not any(ROLES[r] == t for r in roles)}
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
            truth = _DECODE["truth"](raws, self.joint, self.path, self._index, bad, True)
            yield ("truth", *truth)
            self.undecodable += bad[0]
        vec = {}
        for role in ("current", "voltage"):
            topic = INPUTS[role].topic
            raws = pending.get(topic, [])
            ns, xy, zero, bad = _DECODE[role](raws)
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
                    # views on the messages: no copy yet
                    tables.append(_DECODE["samples"](raw))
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


def _match_topic(name: str, wanted: dict[str, str]) -> str | None:
    # Exact suite topic, or the same under a namespace (/ns/motor/current_ab).
    for full, short in wanted.items():
        if name == full or name.endswith(full):
            return short
    return None
