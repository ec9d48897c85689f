"""Decoding serialized (CDR) messages in numpy views: vectors, batches, the truth."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from .. import convert as cv
from .topics import SUITE_TOPICS, TYPESTORE, BagError


def _rows_of(raws: list, idx: np.ndarray, length: int) -> np.ndarray:
    """The serialized messages raws[idx], all ``length`` bytes long, as uint8 rows."""
    buf = np.frombuffer(b"".join(bytes(raws[k]) for k in idx), dtype=np.uint8)
    return buf.reshape(idx.shape[0], length)


def _header_stamps(rows: np.ndarray) -> np.ndarray:
    """Stamps [ns] of CDR rows that start with std_msgs/Header (as header_stamp_ns)."""
    sec = rows[:, 4:8].copy().view("<i4")[:, 0].astype(np.int64)
    nsec = rows[:, 8:12].copy().view("<u4")[:, 0].astype(np.int64)
    return sec * 1_000_000_000 + nsec


def _joint_layout(raw: bytes) -> tuple[np.ndarray, int, int, int, int] | None:
    """Where a serialized JointState keeps what fixes its layout, its velocities and
    positions.

    Returns (indices of the structure bytes: encapsulation, frame_id, names and
    the sequence counts; offset of velocity[0]; number of velocities; offset of
    position[0]; number of positions), or None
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
        pos += -(pos - 4) % 8 if n_pos else 0
        p_data = pos
        pos += 8 * n_pos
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
    return idx, pos, n_vel, p_data, n_pos


def truth_arrays(
    raws: list,
    joint: str | None,
    path: Path,
    index: int | None = None,
    bad: list[int] | None = None,
    positions: bool = False,
) -> tuple[np.ndarray, ...]:
    """Stamps [ns] and rotor speeds of serialized JointState messages, in their order;
    with ``positions`` also the rotor's positions [rad] (NaN where a message has none).

    The rotor's entry is ``index``, else chosen from the first message's names
    (see :func:`_joint_index`); entries without a finite velocity are left out.
    Messages that share one layout (the same length and structure bytes) are
    read in one numpy view; the others are deserialized one by one, and one
    that does not decode is left out (counted in ``bad[0]`` when given).
    """
    n = len(raws)
    ns = np.zeros(n, dtype=np.int64)
    w = np.full(n, np.nan)
    theta = np.full(n, np.nan)
    if n == 0:
        return (ns, w, theta) if positions else (ns, w)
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
        structure, v_data, _, p_data, n_pos = lay
        buf = _rows_of(raws, idx, length)
        same = np.all(buf[:, structure] == buf[0, structure], axis=1)
        rows = buf[same]
        k = idx[same]
        ns[k] = _header_stamps(rows)
        off = v_data + 8 * index
        w[k] = rows[:, off : off + 8].copy().view("<f8")[:, 0]
        if index < n_pos:
            off = p_data + 8 * index
            theta[k] = rows[:, off : off + 8].copy().view("<f8")[:, 0]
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
            if len(msg.position) > index:
                theta[k] = float(msg.position[index])
    keep = np.isfinite(w)
    if positions:
        return ns[keep], w[keep], theta[keep]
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


def vector_rows(raws: list) -> tuple[np.ndarray, np.ndarray, float | None, int]:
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
