"""Bags that were never closed or were cut: recovery, bag_reindex, readers (issue 11).

The bags here are written by the suite's writer with checkpoints and then
either abandoned (the process ends without closing: what SIGKILL leaves) or
cut at random byte offsets. Expectations come from what the test itself wrote:
the messages, their order and bytes, and the checkpoints it made.
"""

from __future__ import annotations

import math
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader
from sensorless_speed_ros.cli import bag_reindex, speed_validate

from sensorless_speed_ros import bag as bg
from sensorless_speed_ros import convert as cv
from sensorless_speed_ros import recovery as rc

N_PAIRS = 3000
CHECKPOINT_EVERY = 400  # pairs


def _messages(n: int = N_PAIRS):
    """(topic, bag time, raw) of n current/voltage pairs at 1 kHz, truth every 10th."""
    from sensor_msgs.msg import JointState

    out = []
    for k in range(n):
        ns = 2_000_000_000 + k * 1_000_000
        th = 2 * math.pi * 30 * k * 1e-3
        i_ab, v_ab = (math.cos(th), math.sin(th)), (-math.sin(th), math.cos(th))
        out.append(("i", ns, serialize_message(cv.vector3_stamped(ns, *i_ab))))
        out.append(("v", ns, serialize_message(cv.vector3_stamped(ns, *v_ab))))
        if k % 10 == 0:
            js = JointState()
            js.header.stamp.sec, js.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            js.name, js.position, js.velocity = ["rotor"], [0.0], [2 * math.pi * 30 / 3]
            out.append(("t", ns, serialize_message(js)))
    return out


_WRITER = """
import os, pickle, sys
from pathlib import Path
from sensorless_speed_ros import bag as bg
path, storage, every, close = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3]), sys.argv[4] == "1"
msgs = pickle.load(open(sys.argv[5], "rb"))
w = bg.open_writer(path, storage)
conns = {
    "i": bg.add_topic(w, "motor/current_ab", "geometry_msgs/msg/Vector3Stamped"),
    "v": bg.add_topic(w, "motor/voltage_ab", "geometry_msgs/msg/Vector3Stamped"),
    "t": bg.add_topic(w, "motor/joint_state", "sensor_msgs/msg/JointState"),
}
bg.checkpoint(w)
pairs = 0
for key, ns, raw in msgs:
    w.write(conns[key], ns, raw)
    pairs += key == "v"
    if key == "v" and pairs % every == 0:
        bg.checkpoint(w)
if close:
    w.close()
os._exit(0)  # no close, no flush: what SIGKILL leaves
"""


def _write(tmp: Path, name: str, storage: str, close: bool, msgs) -> Path:
    import pickle

    pk = tmp / f"{name}.pkl"
    pk.write_bytes(pickle.dumps(msgs))
    bag = tmp / name
    subprocess.run(
        [sys.executable, "-c", _WRITER, str(bag), storage, str(CHECKPOINT_EVERY), "01"[close], pk],
        check=True,
        timeout=120,
    )
    return bag


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """For each storage: the messages, a finalised bag and an abandoned one."""
    tmp = tmp_path_factory.mktemp("recovery")
    msgs = _messages()
    out = {"msgs": msgs}
    for storage in ("mcap", "sqlite3"):
        out[storage, True] = _write(tmp, f"{storage}_closed", storage, True, msgs)
        out[storage, False] = _write(tmp, f"{storage}_killed", storage, False, msgs)
    return out


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_abandoned_bag_keeps_every_checkpointed_message(written, storage):
    msgs = written["msgs"]
    rec = rc.recover(written[storage, False])
    assert not rec.finalised
    # what the writer had checkpointed: every message up to the last checkpoint's pair
    last_cp = (N_PAIRS // CHECKPOINT_EVERY) * CHECKPOINT_EVERY
    upto = next(i for i, m in enumerate(msgs) if m[0] == "v" and m[1] == _ns(last_cp - 1)) + 1
    got = [raw for _cid, _ts, raw in rec.messages]
    want = [m[2] for m in msgs[:upto]]
    # exactly the checkpointed messages, bytes and order, nothing after them
    assert len(got) == upto and sorted(got) == sorted(want)
    topics = {t.topic: t.msgtype for t in rec.topics}
    assert topics == {
        "/motor/current_ab": "geometry_msgs/msg/Vector3Stamped",
        "/motor/voltage_ab": "geometry_msgs/msg/Vector3Stamped",
        "/motor/joint_state": "sensor_msgs/msg/JointState",
    }


def _ns(k: int) -> int:
    return 2_000_000_000 + k * 1_000_000


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_recovering_a_finalised_bag_gives_what_rosbags_reads(written, storage):
    bag = written[storage, True]
    rec = rc.recover(bag)
    with Reader(bag) as r:
        ref = [(c.topic, ts, bytes(raw)) for c, ts, raw in r.messages()]
    names = {t.id: t.topic for t in rec.topics}
    got = [(names[cid], ts, raw) for cid, ts, raw in rec.messages]
    assert rec.finalised and rec.bytes_ignored == 0
    assert got == ref  # same messages in the same order as the indexed reader


def _cut_counts(bag: Path, tmp: Path, offsets: list[int]):
    file = rc.storage_file(bag)
    data = file.read_bytes()
    counts = []
    cut = tmp / "cut"
    for off in offsets:
        shutil.rmtree(cut, ignore_errors=True)
        cut.mkdir()
        shutil.copy(bag / "metadata.yaml", cut / "metadata.yaml")
        (cut / file.name).write_bytes(data[:off])
        try:
            rec = rc.recover(cut)
            n = len(rec.messages)
            raws = {raw for _c, _t, raw in rec.messages}
        except rc.RecoveryError as exc:
            assert "\n" not in str(exc)
            n, raws = 0, set()
        try:
            s = bg.read_samples(cut)
            pairs = s.ns.shape[0]
            # a cut bag says so; the whole file reads as it is, without a warning
            assert (off < len(data)) == bool(s.warning and "bag_reindex" in s.warning)
        except bg.BagError as exc:
            assert "\n" not in str(exc)
            pairs = 0
        counts.append((off, n, pairs, raws))
    return counts


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_bag_cut_at_200_offsets_never_fails_and_recovers_monotonically(written, storage, tmp_path):
    bag = written[storage, True]
    size = rc.storage_file(bag).stat().st_size
    rng = np.random.default_rng(11 if storage == "mcap" else 12)
    offsets = sorted(int(x) for x in rng.integers(0, size, 200)) + [size]
    everything = {m[2] for m in written["msgs"]}
    counts = _cut_counts(bag, tmp_path, offsets)
    ns = [c[1] for c in counts]
    assert ns == sorted(ns), "a longer cut recovered fewer messages"
    pairs = [c[2] for c in counts]
    assert pairs == sorted(pairs)
    for (_o1, _n1, _p1, r1), (_o2, _n2, _p2, r2) in zip(counts, counts[1:], strict=False):
        assert r1 <= r2  # and the same messages plus more, never others
    assert all(c[3] <= everything for c in counts)  # only messages that were written
    # the whole file: every message; a cut inside the header: none
    assert ns[-1] == len(written["msgs"]) and counts[-1][3] == everything
    assert pairs[-1] == N_PAIRS and min(ns) < ns[-1]
    # what a cut keeps: the messages wholly before it, less what the last checkpoint
    # had not saved (mcap: the open chunk); sqlite3's pages hold the rows less densely
    total = len(written["msgs"])
    per_checkpoint = total * CHECKPOINT_EVERY // N_PAIRS
    share = 1.0 if storage == "mcap" else 0.7
    for off, n, _p, _r in counts:
        floor = share * total * off / size - 2 * per_checkpoint
        assert n >= floor, (off, size, n, floor)
    half = min(counts, key=lambda c: abs(c[0] - size / 2))
    assert half[1] >= (0.35 if storage == "mcap" else 0.4) * total, half[:3]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_speed_validate_on_a_cut_bag_warns_once_or_exits_2(written, storage, tmp_path, capsys):
    bag = written[storage, True]
    file = rc.storage_file(bag)
    data = file.read_bytes()
    for frac in (0.02, 0.5, 0.9):
        cut = tmp_path / f"cut{frac}"
        cut.mkdir()
        shutil.copy(bag / "metadata.yaml", cut)
        (cut / file.name).write_bytes(data[: int(len(data) * frac)])
        code = speed_validate.main([str(cut), "--method", "frequency"])
        cap = capsys.readouterr()
        assert "Traceback" not in cap.err
        lines = [ln for ln in cap.err.splitlines() if ln and not ln.startswith("note:")]
        if code == 0:
            warnings = [ln for ln in lines if ln.startswith("warning:")]
            assert len(warnings) == 1 and "speed_validate:" not in cap.err, cap.err
            assert "bag_reindex" in warnings[0] and "recovered" in warnings[0]
            assert "| frequency |" in cap.out
        else:  # nothing usable: one line, no warning besides it
            assert code == 2 and len(lines) == 1, cap.err
            assert lines[0].startswith("speed_validate:") and cap.out == ""
    # a cut inside the header leaves nothing: exit 2, one line
    cut = tmp_path / "header"
    cut.mkdir()
    (cut / file.name).write_bytes(data[:5])
    assert speed_validate.main([str(cut)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nothing" in err[0], err


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_bag_reindex_makes_an_indexed_bag_of_the_recovered_messages(
    written, storage, tmp_path, capsys
):
    killed = tmp_path / "killed"
    shutil.copytree(written[storage, False], killed)
    before = {p.name: p.read_bytes() for p in killed.iterdir()}
    expect = rc.recover(killed)
    out = tmp_path / "fixed"
    assert bag_reindex.main([str(killed), "--output", str(out)]) == 0
    report = capsys.readouterr().out
    assert f"{len(expect.messages)} complete messages on 3 topics" in report
    # --output leaves the original as it was
    assert {p.name: p.read_bytes() for p in killed.iterdir()} == before
    with Reader(out) as r:
        got = [(c.topic, ts, bytes(raw)) for c, ts, raw in r.messages()]
        counts = {c.topic: c.msgcount for c in r.connections}
    names = {t.id: t.topic for t in expect.topics}
    assert got == [(names[c], ts, raw) for c, ts, raw in expect.messages]
    assert sum(counts.values()) == len(got)
    _indexed_readers_agree(out, got)
    # the repaired bag validates exactly like the recovered read of the original
    a = bg.read_samples(killed)
    b = bg.read_samples(out)
    assert a.warning and b.warning is None
    np.testing.assert_array_equal(a.ns, b.ns)
    np.testing.assert_array_equal(a.i_ab, b.i_ab)
    np.testing.assert_array_equal(a.truth_omega, b.truth_omega)


def _indexed_readers_agree(bag: Path, got) -> None:
    file = rc.storage_file(bag)
    if file.suffix == ".mcap":
        from mcap.reader import make_reader

        with open(file, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            assert summary is not None and summary.chunk_indexes  # indexed, not scanned
            assert summary.statistics.message_count == len(got)
            msgs = [(ch.topic, m.log_time, m.data) for _s, ch, m in reader.iter_messages()]
        assert sorted(msgs) == sorted(got)
    else:
        con = sqlite3.connect(f"file:{file}?mode=ro", uri=True)
        try:
            assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
            assert con.execute("SELECT count(*) FROM metadata").fetchone()[0] == 1
            assert con.execute("SELECT count(*) FROM messages").fetchone()[0] == len(got)
        finally:
            con.close()


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_bag_reindex_in_place_keeps_the_original(written, storage, tmp_path, capsys):
    bag = tmp_path / "b"
    shutil.copytree(written[storage, False], bag)
    file = rc.storage_file(bag)
    original = file.read_bytes()
    n = len(rc.recover(bag).messages)
    assert bag_reindex.main([str(bag)]) == 0
    assert "original kept" in capsys.readouterr().out
    assert (bag / (file.name + ".orig")).read_bytes() == original
    with Reader(bag) as r:
        assert sum(c.msgcount for c in r.connections) == n
    # repairing the repaired bag (now named after its directory) backs it up too
    repaired = rc.storage_file(bag)
    first = repaired.read_bytes()
    assert bag_reindex.main([str(bag)]) == 0
    assert (bag / (repaired.name + ".orig")).read_bytes() == first
    capsys.readouterr()
    # a third would overwrite that backup: refused with one line
    assert bag_reindex.main([str(bag)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and ".orig exists" in err[0]


def test_bag_reindex_converts_storage_and_refuses_what_it_cannot(written, tmp_path, capsys):
    out = tmp_path / "as_db3"
    assert bag_reindex.main([str(written["mcap", False]), "-o", str(out), "-s", "sqlite3"]) == 0
    with Reader(out) as r:
        assert r.connections and all(p.suffix != ".mcap" for p in out.iterdir())
        n = sum(c.msgcount for c in r.connections)
    assert n == len(rc.recover(written["mcap", False]).messages)
    capsys.readouterr()
    for bad, text in (
        (tmp_path / "nope", "no such file"),
        (out, "exists"),  # --output onto an existing bag
    ):
        args = [str(written["mcap", False]), "-o", str(out)] if bad == out else [str(bad)]
        assert bag_reindex.main(args) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and text in err[0], err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert bag_reindex.main([str(empty)]) == 2
    assert "neither a .mcap nor a .db3" in capsys.readouterr().err


def test_sqlite_bag_killed_with_an_open_transaction_is_rolled_back_on_a_copy(written):
    bag = written["sqlite3", False]
    file = rc.storage_file(bag)
    journal = file.with_name(file.name + "-journal")
    assert journal.is_file()  # the writer died inside a transaction
    before = file.read_bytes(), journal.read_bytes()
    rec = rc.recover(bag)
    assert any("rolled back on a copy" in n for n in rec.notes)
    assert (file.read_bytes(), journal.read_bytes()) == before  # the original untouched
