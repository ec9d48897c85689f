"""speed_validate on a fleet: many bags in one call, local worker processes or a dask cluster.

Every fleet row is compared with the row of a single-bag run of the same bag (the
independent computation here); a broken bag gives its error row and the others
complete; the cluster run uses a scheduler and a worker started by the test on
loopback, stopped by their PIDs.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import ROOT
from sensorless_speed_ros.cli import speed_validate
from sensorless_speed_ros.cli.fleet import expand_bags

SHIPPED = ["paper_step", "constant_matched", "foc_idle_load_step_ipm"]
METHODS = ["frequency", "flux_pll"]
#: A fleet of another stack's bags: its topics named by role, the rotor's joint named,
#: and the salient motor's params file (flux_pll with the default Table 1 motor instead
#: gives other rows): a worker that dropped any of them gives other rows or errors.
FOREIGN_ARGS = [
    "--params",
    str(ROOT / "config" / "foc_idle_load_step_ipm.yaml"),
    "--topic",
    "current=/drive/i_abc",
    "--topic",
    "voltage=/drive/u_ref",
    "--topic",
    "truth=/joint_states",
    "--joint",
    "rotor_joint",
]


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    """A folder of three shipped bags and one whose metadata is garbage."""
    root = tmp_path_factory.mktemp("fleet")
    for name in SHIPPED:
        shutil.copytree(ROOT / "bags" / name, root / name)
    broken = root / "broken"
    broken.mkdir()
    (broken / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    return root


@pytest.fixture(scope="module")
def single_rows(fleet, tmp_path_factory):
    """Each good bag validated alone (the single-bag path, in this process)."""
    out = {}
    d = tmp_path_factory.mktemp("single")
    for name in SHIPPED:
        report = d / f"{name}.json"
        rc = speed_validate.main([str(fleet / name), "--method", *METHODS, "--json", str(report)])
        assert rc == 0
        out[str(fleet / name)] = json.loads(report.read_text())
    return out


@pytest.fixture(scope="module")
def foreign_fleet(tmp_path_factory):
    """Two bags of the salient FOC motor (1 s at 4 kHz, seeds 0 and 1) in a foreign layout."""
    from dataclasses import replace

    from helpers import write_foreign_bag
    from records import simulated
    from sensorless_speed.cases import foc_case

    root = tmp_path_factory.mktemp("foreign_fleet")
    sc, drive, _, plant, rate, _ = foc_case(ROOT / "config" / "foc_idle_load_step_ipm.yaml", {})
    for seed in (0, 1):
        s = simulated(replace(sc, duration=1.0), plant, drive, sample_rate=rate, seed=seed)
        write_foreign_bag(root / f"axis{seed}", s, phase=True, voltage=True)
    return root


@pytest.fixture(scope="module")
def foreign_single_rows(foreign_fleet, tmp_path_factory):
    out = {}
    d = tmp_path_factory.mktemp("foreign_single")
    for bag in sorted(foreign_fleet.iterdir()):
        report = d / f"{bag.name}.json"
        rc = speed_validate.main(
            [str(bag), "--method", *METHODS, *FOREIGN_ARGS, "--json", str(report)]
        )
        assert rc == 0
        out[str(bag)] = json.loads(report.read_text())
    return out


def test_a_fleet_passes_params_topics_and_joint_to_its_workers(
    foreign_fleet, foreign_single_rows, tmp_path
):
    report = tmp_path / "fleet.json"
    argv = [str(foreign_fleet), "--method", *METHODS, "--jobs", "2", "--json", str(report)]
    assert speed_validate.main([*argv, *FOREIGN_ARGS]) == 0
    rows, errors = _fleet_rows(report)
    assert not errors and rows == foreign_single_rows
    # the same fleet without the params file: flux_pll with the default motor, other rows
    assert speed_validate.main([*argv, *FOREIGN_ARGS[2:]]) == 0
    default_motor, _ = _fleet_rows(report)
    for bag, bag_rows in default_motor.items():
        flux = [r for r in bag_rows if r["method"] == "flux_pll"]
        assert flux != [r for r in foreign_single_rows[bag] if r["method"] == "flux_pll"]
    # without the topic map no bag has usable topics: every bag an error row
    assert speed_validate.main([*argv, *FOREIGN_ARGS[:2]]) == 2
    rows, errors = _fleet_rows(report)
    assert not rows and len(errors) == 2
    assert all("no usable topics" in e for e in errors.values())


def _fleet_rows(report: Path) -> tuple[dict, dict]:
    rows, errors = {}, {}
    for row in json.loads(report.read_text()):
        bag = row.pop("bag")
        if "error" in row:
            errors[bag] = row["error"]
        else:
            rows.setdefault(bag, []).append(row)
    return rows, errors


def test_expand_bags_takes_folders_globs_and_files(fleet):
    bags = expand_bags([str(fleet)])
    assert [Path(b).name for b in bags] == sorted([*SHIPPED, "broken"])
    globbed = expand_bags([str(fleet / "paper_*"), str(fleet / "paper_step")])
    assert globbed == [str(fleet / "paper_step")]  # once each
    assert expand_bags(["/no/such/bag"]) == ["/no/such/bag"]  # kept: its row says why


@pytest.mark.parametrize("jobs", [1, 2])
def test_fleet_rows_equal_single_bag_rows_and_a_broken_bag_is_one_row(
    fleet, single_rows, tmp_path, jobs, capsys
):
    report = tmp_path / "fleet.json"
    csv_dir = tmp_path / "csv"
    rc = speed_validate.main(
        [
            str(fleet),
            "--method",
            *METHODS,
            "--jobs",
            str(jobs),
            "--json",
            str(report),
            "--csv",
            str(csv_dir),
        ]
    )
    assert rc == 2  # one bag failed
    printed = capsys.readouterr()
    rows, errors = _fleet_rows(report)
    assert list(errors) == [str(fleet / "broken")]
    assert "metadata" in errors[str(fleet / "broken")] and "\n" not in errors[str(fleet / "broken")]
    assert rows == single_rows  # every key of every row, exactly
    # one table with a bag column, the error line after it
    assert "| bag | method |" in printed.out
    assert f"{fleet / 'broken'}: error:" in printed.out
    assert "3 of 4 bags validated" in printed.err
    assert sorted(p.name for p in csv_dir.iterdir()) == sorted(f"{n}.csv" for n in SHIPPED)


def _start(cmd: list[str], pattern: str, timeout: float = 60.0):
    """Start a process and wait for a line matching ``pattern`` on its stderr (readiness)."""
    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=os.environ.copy()
    )
    deadline = time.monotonic() + timeout
    seen = []
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if not line:
            if proc.poll() is not None:
                break
            continue
        seen.append(line)
        m = re.search(pattern, line)
        if m:
            return proc, m
    _stop(proc)
    raise AssertionError(f"{cmd[0]} not ready: {''.join(seen)[-2000:]}")


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=15)


def test_cluster_run_gives_the_local_rows(foreign_fleet, foreign_single_rows, tmp_path):
    """`dask scheduler` and `dask worker` (as the README shows), on loopback; the foreign
    fleet with its params file, topic map and joint."""
    dask = str(Path(sys.executable).with_name("dask"))
    scheduler, m = _start(
        [dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"],
        r"Scheduler at:\s+(tcp://127\.0\.0\.1:\d+)",
    )
    procs = [scheduler]
    try:
        address = m.group(1)
        worker, _ = _start(
            [
                dask,
                "worker",
                address,
                "--nworkers",
                "1",
                "--nthreads",
                "1",
                "--no-dashboard",
                "--host",
                "127.0.0.1",
            ],
            r"Registered to",
        )
        procs.append(worker)
        report = tmp_path / "cluster.json"
        bags = [str(b) for b in sorted(foreign_fleet.iterdir())]
        rc = speed_validate.main(
            [*bags, "--method", *METHODS, *FOREIGN_ARGS, "--scheduler", address]
            + ["--json", str(report)]
        )
        assert rc == 0
        rows, errors = _fleet_rows(report)
        assert not errors
        assert rows == foreign_single_rows
    finally:
        for p in reversed(procs):
            _stop(p)


def _no_timing(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "cpu_ns_per_sample"} for r in rows]


def test_speed_compare_runs_its_cases_and_bags_on_the_same_machinery():
    """speed_compare's tasks on two dask workers give the rows of the in-process run
    (everything but the measured CPU time)."""
    from sensorless_speed_ros.cli import compare
    from sensorless_speed_ros.cli.fleet import map_tasks

    tasks = [
        (name, ["frequency", "paper"], str(ROOT / "config"), None)
        for name in ("matched_voltage", "R_x0.5")
    ]
    local = [compare.run_case(t) for t in tasks]
    remote = map_tasks(compare.run_case, tasks, workers=2)
    assert [_no_timing(r) for r in remote] == [_no_timing(r) for r in local]
    one = compare.run_bags(ROOT / "bags", ROOT / "config", ["frequency"], jobs=1)
    two = compare.run_bags(ROOT / "bags", ROOT / "config", ["frequency"], jobs=2)
    assert _no_timing(two) == _no_timing(one)
    assert {r["case"] for r in one} == {f"bag {n}" for n in (*SHIPPED, "paper_noise", "paper_sine")}


def test_progress_is_a_bar_on_a_terminal_and_lines_otherwise():
    import io

    from sensorless_speed_ros.cli.fleet import BagResult, Progress

    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    tty, plain = Tty(), io.StringIO()
    for stream in (tty, plain):
        p = Progress(2, stream=stream)
        p.update(BagResult(bag="a", samples=1000))
        p.update(BagResult(bag="b", error="broken"))
    bar = tty.getvalue()
    assert bar.startswith("\r[###############...............] 1/2 bags")
    assert "\r[##############################] 2/2 bags" in bar and bar.endswith("\n")
    lines = plain.getvalue().splitlines()
    assert lines[0].startswith("speed_validate: 1/2 bags (a: 1000 samples)")
    assert lines[1].startswith("speed_validate: 2/2 bags (b: failed)")
    assert all("M samples/s" in x and "ETA" in x for x in lines)
