"""Recovering the complete messages of a bag that was never closed (or was cut).

A recorder killed by SIGKILL or a power loss leaves a bag directory whose
storage file has no end: an mcap file without summary and footer, a sqlite3
file without its end-of-recording metadata, or either one cut at any byte.
These functions read such a file directly from its format, without the index:

- mcap: the records of the data section in file order; a chunk counts when its
  whole record is on disk (the MCAP format's own guarantee: a file cut anywhere
  keeps its complete chunks), stray message records likewise.
- sqlite3: the table b-tree leaf pages of the file (sqlite's file format,
  https://www.sqlite.org/fileformat2.html), rows of the ``messages`` and
  ``topics`` tables told apart by their column types, overflow chains followed;
  a hot rollback journal (a crash during a commit) is rolled back on a copy
  first, never on the original.

Either way a message is recovered exactly when all of its bytes are on disk,
so cutting a file later never recovers fewer messages. ``reindex`` writes what
was recovered into a new, finalised bag (what ``ros2 bag reindex`` does for
rosbag2).
"""

from __future__ import annotations

import os
import shutil
import sqlite3
import struct
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path

from . import writer as bg

#: Placeholder type hash for a type neither the bag nor the typestore describes.
UNKNOWN_HASH = "RIHS01_" + "0" * 64

_MCAP_MAGIC = b"\x89MCAP0\r\n"
_SQLITE_MAGIC = b"SQLite format 3\x00"
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_MSG = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time


class RecoveryError(Exception):
    """Nothing of the file can be recovered; the message is one line."""


@dataclass(frozen=True)
class RecoveredTopic:
    """A topic (connection) as the storage file describes it."""

    id: int
    topic: str
    msgtype: str
    serialization_format: str = "cdr"
    #: offered QoS profiles as rosbag2 stores them (YAML text), may be empty
    offered_qos_profiles: str = ""
    #: the type's RIHS01 hash if the file holds it, else ""
    digest: str = ""
    #: the message definition the file holds (ros2msg/ros2idl text), may be empty
    msgdef: str = ""
    msgcount: int = 0


@dataclass
class Recovery:
    """The complete messages of one storage file, in bag-time order."""

    storage: str
    file: Path
    topics: list[RecoveredTopic]
    #: (topic id, bag time [ns], serialized message), stably sorted by time
    messages: list[tuple[int, int, bytes]]
    bytes_total: int
    #: bytes of the file up to the end of its last complete record (mcap) or page (sqlite3)
    bytes_used: int
    #: the file ends as a closed recording does (mcap footer, sqlite3 end metadata)
    finalised: bool
    #: messages whose topic the file no longer describes (dropped)
    orphans: int = 0
    #: damaged records stepped over, and their bytes (mcap)
    damaged_records: int = 0
    damaged_bytes: int = 0
    notes: list[str] = field(default_factory=list)

    @property
    def bytes_ignored(self) -> int:
        return max(0, self.bytes_total - self.bytes_used)


def storage_file(bagdir: Path) -> Path:
    """The storage file of a bag directory (one .mcap or .db3 file), or a file itself."""
    if bagdir.is_file():
        return bagdir
    files = sorted(p for p in bagdir.iterdir() if p.suffix in (".mcap", ".db3") and p.is_file())
    if not files:
        raise RecoveryError(f"{bagdir}: neither a .mcap nor a .db3 file in it; not a bag")
    if len(files) > 1:
        names = ", ".join(p.name for p in files)
        raise RecoveryError(f"{bagdir}: several storage files ({names}); split bags unsupported")
    return files[0]


def recover(path: Path) -> Recovery:
    """Recover the complete messages of a bag directory or storage file."""
    path = Path(path)
    file = storage_file(path)
    if file.suffix == ".mcap":
        return scan_mcap(file)
    return scan_db3(file)


# -- mcap ------------------------------------------------------------------------
def _string(buf: memoryview, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    return bytes(buf[pos : pos + n]).decode("utf8", "replace"), pos + n


def _mcap_map(buf: memoryview, pos: int) -> dict[str, str]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    end = pos + n
    out = {}
    while pos < end:
        k, pos = _string(buf, pos)
        v, pos = _string(buf, pos)
        out[k] = v
    return out


class _McapState:
    def __init__(self) -> None:
        self.schemas: dict[int, tuple[str, str, str]] = {}
        self.channels: dict[int, tuple[int, str, str, str]] = {}
        self.messages: list[tuple[int, int, bytes]] = []
        self.hashes: dict[str, str] = {}
        #: damaged stretches stepped over: (records, bytes) at the top level and in chunks
        self.damaged_records = 0
        self.damaged_bytes = 0


#: opcodes of the records an mcap file may hold (a damaged opcode is none of them)
_MCAP_OPS = frozenset(range(0x01, 0x11))


def _chunk_fits(buf: memoryview, pos: int, end: int) -> bool:
    """A chunk record starts at pos: its length fields agree with each other."""
    if buf[pos] != 0x06 or pos + 9 + 40 > end:
        return False
    (length,) = _U64.unpack_from(buf, pos + 1)
    body = pos + 9
    if body + length > end:
        return False
    (clen,) = _U32.unpack_from(buf, body + 28)
    if clen > 32 or body + 32 + clen + 8 > end:
        return False
    (rlen,) = _U64.unpack_from(buf, body + 32 + clen)
    return 8 + 8 + 8 + 4 + 4 + clen + 8 + rlen == length


def _message_fits(buf: memoryview, pos: int, end: int, st: _McapState, t0: int, t1: int) -> bool:
    """A message record of a known channel, stamped within its chunk, starts at pos."""
    if buf[pos] != 0x05 or pos + 9 + 22 > end:
        return False
    (length,) = _U64.unpack_from(buf, pos + 1)
    if length < 22 or pos + 9 + length > end:
        return False
    cid, _seq, log_time, _pub = _MSG.unpack_from(buf, pos + 9)
    return cid in st.channels and t0 <= log_time <= t1


def _resync(buf: memoryview, pos: int, end: int, fits) -> int:
    """The next position after pos where a record fits, or end."""
    data = buf.obj if isinstance(buf.obj, (bytes, bytearray)) else bytes(buf)
    op = 0x06 if fits is _chunk_fits else 0x05
    p = pos + 1
    while True:
        p = data.find(op, p, end)
        if p < 0:
            return end
        if fits(buf, p, end):
            return p
        p += 1


def _mcap_records(
    buf: memoryview,
    pos: int,
    end: int,
    st: _McapState,
    top: bool,
    window: tuple[int, int] = (0, 2**64 - 1),
) -> int:
    """Parse the records in buf[pos:end]; returns where the last complete one ends.

    A damaged record (an impossible opcode or length) is stepped over to the
    next record that fits (a chunk whose length fields agree, inside a chunk a
    message of a known channel stamped within the chunk's time window): the
    damage costs what it hit, not the rest of the file.
    """
    from rosbags.rosbag2.storage_mcap import decompress

    def fits(b, p, e):
        return _message_fits(b, p, e, st, *window)

    while pos + 9 <= end:
        op = buf[pos]
        (length,) = _U64.unpack_from(buf, pos + 1)
        body = pos + 9
        stop = body + length
        if op not in _MCAP_OPS or stop > end:
            nxt = _resync(buf, pos, end, _chunk_fits if top else fits)
            if nxt >= end and top:
                break  # the record is cut (or nothing fits after it): the end of the data
            st.damaged_records += 1
            st.damaged_bytes += nxt - pos
            pos = nxt
            continue
        try:
            if op == 0x05:
                cid, _seq, log_time, _pub = _MSG.unpack_from(buf, body)
                st.messages.append((cid, log_time, bytes(buf[body + 22 : stop])))
            elif op == 0x06 and top:
                t0, t1, size = struct.unpack_from("<QQQ", buf, body)
                (crc,) = _U32.unpack_from(buf, body + 24)
                compression, p = _string(buf, body + 28)
                (csize,) = _U64.unpack_from(buf, p)
                p += 8
                if p + csize > stop:
                    raise ValueError("chunk data exceeds its record")
                raw = bytes(buf[p : p + csize])
                data = raw if not compression else decompress(raw, compression, size, crc)
                inner = memoryview(data)
                _mcap_records(inner, 0, len(data), st, top=False, window=(t0, t1))
            elif op == 0x03:
                (sid,) = _U16.unpack_from(buf, body)
                name, p = _string(buf, body + 2)
                encoding, p = _string(buf, p)
                (n,) = _U32.unpack_from(buf, p)
                text = bytes(buf[p + 4 : p + 4 + n]).decode("utf8", "replace")
                st.schemas[sid] = (name, encoding, text)
            elif op == 0x04:
                cid, sid = struct.unpack_from("<HH", buf, body)
                topic, p = _string(buf, body + 4)
                encoding, p = _string(buf, p)
                meta = _mcap_map(buf, p)
                st.channels[cid] = (sid, topic, encoding, meta.get("offered_qos_profiles", ""))
            elif op == 0x0C and top:  # rosbag2's metadata record: type hashes
                name, p = _string(buf, body)
                if name == "rosbag2":
                    _mcap_hashes(_mcap_map(buf, p).get("serialized_metadata", ""), st)
        except Exception:  # a damaged record of complete length: skip it alone
            st.damaged_records += 1
            st.damaged_bytes += stop - pos
        pos = stop
    return pos


def _mcap_hashes(text: str, st: _McapState) -> None:
    import yaml

    try:
        info = yaml.safe_load(text)["rosbag2_bagfile_information"]
        for t in info.get("topics_with_message_count", []):
            meta = t["topic_metadata"]
            if meta.get("type_description_hash"):
                st.hashes[meta["name"]] = meta["type_description_hash"]
    except Exception:
        return


def scan_mcap(file: Path) -> Recovery:
    """Every complete message of an mcap file, whatever its end looks like."""
    data = file.read_bytes()
    buf = memoryview(data)
    if len(data) < 8 or data[:8] != _MCAP_MAGIC:
        raise RecoveryError(f"{file}: not an mcap file (no magic at its start); nothing to read")
    st = _McapState()
    used = _mcap_records(buf, 8, len(data), st, top=True)
    finalised = len(data) >= 8 + 37 and data[-8:] == _MCAP_MAGIC and used >= len(data) - 8
    if finalised:
        used = len(data)
    topics = []
    for cid, (sid, topic, encoding, qos) in sorted(st.channels.items()):
        name, _enc, text = st.schemas.get(sid, ("", "", ""))
        topics.append(
            RecoveredTopic(cid, topic, name, encoding or "cdr", qos, st.hashes.get(topic, ""), text)
        )
    rec = _finish("mcap", file, topics, st.messages, len(data), used, finalised)
    rec.damaged_records, rec.damaged_bytes = st.damaged_records, st.damaged_bytes
    return rec


def _finish(
    storage: str,
    file: Path,
    topics: list[RecoveredTopic],
    messages: list[tuple[int, int, bytes]],
    total: int,
    used: int,
    finalised: bool,
) -> Recovery:
    known = {t.id for t in topics}
    kept = [m for m in messages if m[0] in known]
    kept.sort(key=lambda m: m[1])  # stable: recording order among equal times
    counts: dict[int, int] = {}
    for cid, _ts, _raw in kept:
        counts[cid] = counts.get(cid, 0) + 1
    topics = [replace(t, msgcount=counts.get(t.id, 0)) for t in topics]
    return Recovery(
        storage, file, topics, kept, total, used, finalised, orphans=len(messages) - len(kept)
    )


# -- sqlite3 ---------------------------------------------------------------------
def _varint(buf: bytes, pos: int) -> tuple[int, int]:
    value = 0
    for i in range(8):
        b = buf[pos + i]
        value = (value << 7) | (b & 0x7F)
        if b < 0x80:
            return value, pos + i + 1
    return (value << 8) | buf[pos + 8], pos + 9


def _record(payload: bytes) -> list:
    """Decode an sqlite record (header of serial types, then the values)."""
    hsize, pos = _varint(payload, 0)
    types = []
    while pos < hsize:
        t, pos = _varint(payload, pos)
        types.append(t)
    pos = hsize
    values: list = []
    for t in types:
        if t == 0:
            values.append(None)
        elif t <= 6:
            n = (0, 1, 2, 3, 4, 6, 8)[t]
            values.append(int.from_bytes(payload[pos : pos + n], "big", signed=True))
            pos += n
        elif t == 7:
            values.append(struct.unpack_from(">d", payload, pos)[0])
            pos += 8
        elif t in (8, 9):
            values.append(t - 8)
        elif t >= 12:
            n = (t - 12) // 2
            raw = payload[pos : pos + n]
            if len(raw) != n:
                raise ValueError("record shorter than its header")
            values.append(raw if t % 2 == 0 else raw.decode("utf8", "replace"))
            pos += n
        else:
            raise ValueError("reserved serial type")
    return values


def _leaf_rows(data: bytes, page_size: int, usable: int, npages: int):
    """(rowid, values) of every complete row on a table b-tree leaf page of the file."""
    max_local = usable - 35
    min_local = ((usable - 12) * 32 // 255) - 23
    for p in range(1, npages + 1):
        base = (p - 1) * page_size
        hdr = base + (100 if p == 1 else 0)
        if data[hdr] != 0x0D:
            continue
        (ncells,) = struct.unpack_from(">H", data, hdr + 3)
        for i in range(ncells):
            try:
                (ptr,) = struct.unpack_from(">H", data, hdr + 8 + 2 * i)
                pos = base + ptr
                size, pos = _varint(data, pos)
                rowid, pos = _varint(data, pos)
                if size <= max_local:
                    payload = data[pos : pos + size]
                else:
                    k = min_local + (size - min_local) % (usable - 4)
                    local = k if k <= max_local else min_local
                    parts = [data[pos : pos + local]]
                    remaining = size - local
                    (nxt,) = struct.unpack_from(">I", data, pos + local)
                    while remaining > 0:
                        if not 1 <= nxt <= npages:
                            raise ValueError("overflow page beyond the file")
                        off = (nxt - 1) * page_size
                        take = min(usable - 4, remaining)
                        parts.append(data[off + 4 : off + 4 + take])
                        remaining -= take
                        (nxt,) = struct.unpack_from(">I", data, off)
                    payload = b"".join(parts)
                if len(payload) != size:
                    raise ValueError("cell beyond the page")
                yield rowid, _record(payload)
            except (ValueError, IndexError, struct.error):
                continue  # a cell whose bytes are not all on disk


def _rolled_back_copy(file: Path, tmp: Path) -> Path:
    """A copy of ``file`` with its hot journal (or WAL) applied by sqlite itself."""
    copy = tmp / file.name
    shutil.copyfile(file, copy)
    for suffix in ("-journal", "-wal"):
        side = file.with_name(file.name + suffix)
        if side.is_file():
            shutil.copyfile(side, copy.with_name(copy.name + suffix))
    con = sqlite3.connect(copy)
    try:
        con.execute("SELECT count(*) FROM sqlite_master").fetchall()
    finally:
        con.close()
    return copy


def _sqlite_header(head: bytes) -> tuple[int, int]:
    """(page size, pages the header declares) of an sqlite3 file's first 100 bytes."""
    (page_size,) = struct.unpack_from(">H", head, 16)
    (pages,) = struct.unpack_from(">I", head, 28)
    return (65536 if page_size == 1 else page_size), pages


def db3_unfinalised(file: Path) -> bool:
    """A rosbag2 sqlite3 file that was not closed: hot journal, cut, or no end metadata."""
    if _hot_side_file(file):
        return True
    try:
        with file.open("rb") as f:
            head = f.read(100)
        if len(head) < 100:
            return True
        page_size, pages = _sqlite_header(head)
        if file.stat().st_size < pages * page_size:
            return True
        con = sqlite3.connect(f"file:{file}?immutable=1", uri=True)
        try:
            names = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
            if "metadata" in names:
                return con.execute("SELECT count(*) FROM metadata").fetchone()[0] == 0
        finally:
            con.close()
    except Exception:
        return True
    return False


def _hot_side_file(file: Path) -> bool:
    return any(
        (s := file.with_name(file.name + suffix)).is_file() and s.stat().st_size > 0
        for suffix in ("-journal", "-wal")
    )


def scan_db3(file: Path) -> Recovery:
    """Every complete message of a rosbag2 sqlite3 file, whatever its end looks like."""
    notes = []
    if _hot_side_file(file):
        notes.append("an open transaction's journal was rolled back on a copy")
        with tempfile.TemporaryDirectory(prefix="bag_recover_") as tmp:
            try:
                copy = _rolled_back_copy(file, Path(tmp))
                rec = _scan_db3_file(copy, file.stat().st_size)
            except sqlite3.DatabaseError:
                rec = _scan_db3_file(file, file.stat().st_size)
        rec.file = file
    else:
        rec = _scan_db3_file(file, file.stat().st_size)
    rec.notes.extend(notes)
    return rec


def _scan_db3_file(file: Path, total: int) -> Recovery:
    data = file.read_bytes()
    if len(data) < 100 or data[:16] != _SQLITE_MAGIC:
        raise RecoveryError(f"{file}: not an sqlite3 file (header missing); nothing recoverable")
    page_size, header_pages = _sqlite_header(data)
    usable = page_size - data[20]
    npages = len(data) // page_size
    topics: dict[int, RecoveredTopic] = {}
    defs: dict[str, tuple[str, str]] = {}
    messages: dict[int, tuple[int, int, bytes]] = {}
    finalised = False
    for rowid, v in _leaf_rows(data, page_size, usable, npages):
        kinds = tuple(type(x).__name__ for x in v)
        if kinds == ("NoneType", "int", "int", "bytes"):
            messages[rowid] = (v[1], v[2], v[3])
        elif kinds == ("NoneType", "str", "str", "str", "str", "str"):
            topics[rowid] = RecoveredTopic(rowid, v[1], v[2], v[3], v[4], v[5])
        elif len(v) == 6 and kinds[:4] == ("NoneType", "str", "str", "str"):
            topics[rowid] = RecoveredTopic(rowid, v[1], v[2], v[3], str(v[4] or ""), "")
        elif kinds == ("NoneType", "str", "str", "str", "str"):
            if v[2] in ("ros2msg", "ros2idl", "unknown", ""):  # message_definitions
                defs[v[1]] = (v[3], v[4])
            else:  # topics of a rosbag2 older than Iron (no type hash)
                topics[rowid] = RecoveredTopic(rowid, v[1], v[2], v[3], v[4], "")
        elif kinds == ("NoneType", "int", "str"):
            finalised = True  # the metadata row a closing writer adds
    full = [
        replace(
            t,
            digest=t.digest or defs.get(t.msgtype, ("", ""))[1],
            msgdef=defs.get(t.msgtype, ("", ""))[0],
        )
        for t in sorted(topics.values(), key=lambda t: t.id)
    ]
    ordered = [messages[k] for k in sorted(messages)]  # rowid: recording order
    used = min(npages, header_pages or npages) * page_size
    rec = _finish("sqlite3", file, full, ordered, total, used, finalised)
    if npages < header_pages:
        rec.finalised = False
    return rec


# -- reindex ---------------------------------------------------------------------
def reindex(
    bag: Path, output: Path | None = None, storage: str | None = None, backup: bool = True
) -> tuple[Path, Recovery]:
    """Write the complete messages of ``bag`` into a finalised, indexed bag.

    Like ``ros2 bag reindex``, the bag is repaired where it is (``output``
    None): the new bag is written beside it, fsynced, then put in its place,
    and the original storage file is kept in the bag directory as
    ``<name>.orig`` (``backup`` False deletes it instead: the only way this
    function destroys anything). With ``output`` (which must not exist) the
    original is left untouched. ``storage`` converts (mcap, sqlite3); default
    the original's. Returns the repaired bag's path and what was recovered.
    """

    bag = Path(bag)
    rec = recover(bag)
    storage = storage or rec.storage
    in_place = output is None
    if in_place:
        if not bag.is_dir():
            raise RecoveryError(f"{bag}: a storage file alone; name a new bag with --output")
        orig = rec.file.with_name(rec.file.name + ".orig")
        if orig.exists():
            raise RecoveryError(f"{orig} exists from an earlier repair; move it away first")
        target = Path(tempfile.mkdtemp(prefix=".reindex_", dir=bag.parent)) / bag.name
    else:
        target = Path(output)
        if target.exists():
            raise RecoveryError(f"{target} exists; choose another --output or remove it")
    writer = bg.open_writer(target, storage)
    try:
        conns = {t.id: _add_topic(writer, t) for t in rec.topics}
        for cid, ts, raw in rec.messages:
            writer.write(conns[cid], ts, raw)
        writer.close()
        bg.fsync_dir(target)
    except BaseException:
        shutil.rmtree(target.parent if in_place else target, ignore_errors=True)
        raise
    if in_place:
        sides = [rec.file.with_name(rec.file.name + x) for x in ("-journal", "-wal", "-shm")]
        if backup:
            os.replace(rec.file, orig)
            for side in sides:
                if side.exists():
                    os.replace(side, orig.with_name(orig.name + side.name[len(rec.file.name) :]))
        else:
            rec.file.unlink()
            for side in sides:
                side.unlink(missing_ok=True)
        for p in target.iterdir():  # the storage file first, metadata.yaml last
            if p.name != "metadata.yaml":
                os.replace(p, bag / p.name)
        os.replace(target / "metadata.yaml", bag / "metadata.yaml")
        bg.fsync_dir(bag)
        shutil.rmtree(target.parent, ignore_errors=True)
        target = bag
    return target, rec


def _add_topic(writer, t: RecoveredTopic):
    from rosbags.rosbag2.metadata import parse_qos

    try:
        qos = parse_qos(t.offered_qos_profiles) if t.offered_qos_profiles else []
    except Exception:
        qos = []
    kwargs: dict = {"serialization_format": t.serialization_format, "offered_qos_profiles": qos}
    if t.msgtype in bg.TYPESTORE.fielddefs:
        kwargs["typestore"] = bg.TYPESTORE
    else:
        kwargs["msgdef"] = t.msgdef
        kwargs["rihs01"] = t.digest or UNKNOWN_HASH
    return writer.add_connection(t.topic, t.msgtype, **kwargs)
