"""A damaged bag costs the damaged messages, not the bag (random byte damage).

A recording of 30000 current/voltage pairs (6 uncompressed mcap chunks of about
1 MB) is damaged by overwriting 1, 8 or 64 random bytes of its storage file
(seeded). Every copy must read without an exception, keep at least 29000
pairs with up to 8 bytes hit and 15000 with 64, and a copy whose readable
messages fell short says what was damaged (the storage file, not metadata.yaml).
The expectations come from what the test wrote: the pair count, the stamps.
"""

from __future__ import annotations

import json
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


@pytest.mark.parametrize("nbytes", [1, 8, 64])
def test_random_byte_damage_costs_the_damaged_messages_only(clean_bag, tmp_path, nbytes):
    ok = bg.read_samples(clean_bag)
    assert ok.ns.shape[0] == N and ok.warning is None
    floor = 29_000 if nbytes <= 8 else 15_000
    for copy in range(COPIES):
        bag, where = _damaged(clean_bag, tmp_path / f"c{copy}", nbytes, 1000 * nbytes + copy)
        s = bg.read_samples(bag)  # never an exception
        n = s.ns.shape[0]
        assert n >= floor, (nbytes, copy, where, n, s.warning)
        # only samples that were written: their stamps are the recording's (1 in 20 kHz)
        written = set(ok.ns.tolist())
        assert np.isin(s.ns, ok.ns).mean() >= 1 - nbytes / n, (copy, where)
        assert len(set(s.ns.tolist()) & written) >= floor
        if n < N - nbytes:  # more was lost than the bytes hit: it says where
            assert s.warning is not None, (copy, where, n)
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
