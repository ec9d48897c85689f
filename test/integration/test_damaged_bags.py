"""A damaged bag costs the damaged messages, not the bag (random byte damage).

A recording of 30000 current/voltage pairs (6 uncompressed mcap chunks of about
1 MB) is damaged by overwriting 1, 8 or 64 random bytes of its storage file
(seeded). Every copy must read without an exception; every surviving sample must be
the clean read's at its stamp (at most one changed value a damaged byte); what was
read plus what the reader says it lost must add up to what was written, message by
message; and a copy that lost messages says what was damaged (the storage file, not
metadata.yaml). The expectations come from the clean read of what the test wrote.
"""

from __future__ import annotations

import json
import re
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from sensorless_speed_ros.cli import speed_validate

from sensorless_speed_ros import bag as bg
from sensorless_speed_ros import recovery as rc

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "bench"))
sys.path.insert(0, str(HERE.parent))
N = 30_000
COPIES = 8


@pytest.fixture(scope="module")
def clean_bag(tmp_path_factory):
    from bench_stream import write_pairs_bag

    path = tmp_path_factory.mktemp("damage") / "clean"
    write_pairs_bag(path, N)
    return path


def _damaged(clean: Path, dest: Path, nbytes: int, seed: int) -> tuple[Path, list[int]]:
    shutil.copytree(clean, dest)
    file = rc.storage_file(dest)
    data = bytearray(file.read_bytes())
    rng = np.random.default_rng(seed)
    where = sorted(int(x) for x in rng.integers(0, len(data), nbytes))
    for k in where:
        data[k] = (data[k] + int(rng.integers(1, 256))) % 256  # always a change
    file.write_bytes(bytes(data))
    return dest, where


def _lost_said(warning: str | None) -> int:
    """The messages the reader's warning line says are lost: the records it stepped
    over, or what it read short of what metadata.yaml declares; 0 without a warning."""
    m = re.search(r"read (\d+) (?:complete )?messages of the (\d+)", warning or "")
    if m:
        return int(m.group(2)) - int(m.group(1))
    m = re.search(r"(\d+) messages lost", warning or "")
    return int(m.group(1)) if m else 0


#: The fewest pairs kept: twice the largest loss measured. Over these 8 seeded copies
#: (2026-12-22) 1 byte lost at most 1 pair, 8 bytes 2, 64 bytes 390 (one copy; the
#: others 14-21), and 48 more copies by hand with 64 bytes lost at most 542.
FLOOR = {1: N - 2, 8: N - 4, 64: N - 2 * 542}


@pytest.mark.parametrize("nbytes", [1, 8, 64])
def test_random_byte_damage_costs_the_damaged_messages_only(clean_bag, tmp_path, nbytes):
    ok = bg.read_samples(clean_bag)
    assert ok.ns.shape[0] == N and ok.warning is None
    declared = ok.messages
    n_truth = ok.truth_ns.shape[0]
    for copy in range(COPIES):
        bag, where = _damaged(clean_bag, tmp_path / f"c{copy}", nbytes, 1000 * nbytes + copy)
        s = bg.read_samples(bag)  # never an exception
        n = s.ns.shape[0]
        assert n >= FLOOR[nbytes], (nbytes, copy, where, n, s.warning)
        # every surviving sample is the clean read's at its stamp; a damaged byte in a
        # value (which still decodes) changes one sample's value, no more
        k = np.minimum(np.searchsorted(ok.ns, s.ns), N - 1)
        assert np.array_equal(ok.ns[k], s.ns), (copy, where)  # no stamp that was not written
        same = np.all(ok.i_ab[k] == s.i_ab, axis=1) & np.all(ok.v_ab[k] == s.v_ab, axis=1)
        assert np.count_nonzero(~same) <= nbytes, (copy, where)
        # the count: what was read plus what the reader says it lost is what was written,
        # and every one of the 2 N halves is paired, unpaired, undecodable or lost
        lost = _lost_said(s.warning)
        assert s.messages + lost == declared, (copy, where, s.warning)
        truth_missing = n_truth - s.truth_ns.shape[0]
        assert 2 * n + s.unpaired + s.undecodable + lost - truth_missing == 2 * N, (
            copy,
            where,
            n,
            s.unpaired,
            s.undecodable,
            lost,
            truth_missing,
        )
        if n < N:  # a pair was lost: the reader says so
            assert s.warning is not None or s.unpaired, (copy, where, n)
        if s.warning is not None:
            assert "metadata.yaml declares" in s.warning or "damaged" in s.warning, s.warning
            assert "no usable metadata.yaml" not in s.warning, s.warning


def test_speed_validate_on_a_damaged_bag_exits_0_with_one_warning(clean_bag, tmp_path, capsys):
    # seeded damage that hits a chunk's records (found by the search below, not tuned)
    for seed in range(50):
        bag, _ = _damaged(clean_bag, tmp_path / f"s{seed}", 64, seed)
        s = bg.read_samples(bag)
        if s.warning and "damaged" in s.warning:
            break
        shutil.rmtree(bag)
    else:
        pytest.fail("no seed damaged a record")
    code = speed_validate.main([str(bag), "--method", "frequency", "--json", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert code == 0, err
    warnings = [ln for ln in err.splitlines() if ln.startswith("warning:")]
    assert len(warnings) == 1 and "damaged storage file" in warnings[0], err
    assert "Traceback" not in err
    row = json.loads((tmp_path / "r").read_text())[0]
    assert row["samples"] == s.ns.shape[0] >= 15_000
