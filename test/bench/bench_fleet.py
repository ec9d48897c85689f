"""speed_validate on a fleet: samples/s for 1 and 2 local workers and the cluster path.

    python test/bench/bench_fleet.py        (also part of make bench)
    FLEET_SAMPLES=1000000 python test/bench/bench_fleet.py   (smaller bags)

Four bags of FLEET_SAMPLES samples each (default 5 M; batches of 100, the
frequency method), written once into $TMPDIR/sensorless_fleet_bench and kept.
Each run is the `speed_validate` executable as a user starts it, start-up of its
workers included: --jobs 1, --jobs 2, and --scheduler on a `dask scheduler` with
two `dask worker` processes started here on loopback (their start-up not
counted: a cluster is up before its users come). The ratios are measured side
by side in one run.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

N = int(os.environ.get("FLEET_SAMPLES", "5000000"))
BAGS = 4


def _bags() -> list[Path]:
    from bench_stream import write_bag

    root = Path(tempfile.gettempdir()) / "sensorless_fleet_bench" / f"n{N}"
    root.mkdir(parents=True, exist_ok=True)
    out = []
    for k in range(BAGS):
        path = root / f"bag{k}"
        if not (path / "metadata.yaml").exists():
            print(f"writing {path} ({N} samples)", file=sys.stderr, flush=True)
            write_bag(path, N)
        out.append(path)
    return out


PEAK_RSS: dict[str, float] = {}


def _run(args: list[str], label: str = "") -> float:
    """Seconds of one speed_validate run; the peak RSS of its largest process is kept
    (polled every 50 ms over the client and its worker processes)."""
    import psutil

    t0 = time.perf_counter()
    proc = subprocess.Popen(
        ["speed_validate", *args, "--method", "frequency"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    peak = 0
    root = psutil.Process(proc.pid)
    while proc.poll() is None:
        try:
            family = [root, *root.children(recursive=True)]
            peak = max([peak, *(p.memory_info().rss for p in family if p.is_running())])
        except psutil.Error:
            pass
        time.sleep(0.05)
    err = proc.stderr.read()
    if proc.returncode != 0:
        raise RuntimeError(err[-2000:])
    PEAK_RSS[label] = peak / 1e6
    return time.perf_counter() - t0


def _start(cmd: list[str], pattern: str, count: int = 1) -> tuple[subprocess.Popen, re.Match]:
    """Start a process; wait until ``count`` stderr lines matched ``pattern`` (readiness)."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    while True:
        line = proc.stderr.readline()
        if not line and proc.poll() is not None:
            raise RuntimeError(f"{cmd} exited")
        m = re.search(pattern, line)
        if m:
            count -= 1
            if count == 0:
                return proc, m


def main() -> list[str]:
    bags = [str(b) for b in _bags()]
    dask = str(Path(sys.executable).with_name("dask"))
    total = N * BAGS
    times = {
        "--jobs 1": _run([*bags, "--jobs", "1"], "--jobs 1"),
        "--jobs 2": _run([*bags, "--jobs", "2"], "--jobs 2"),
    }
    scheduler, m = _start(
        [dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"],
        r"Scheduler at:\s+(tcp://127\.0\.0\.1:\d+)",
    )
    procs = [scheduler]
    try:
        address = m.group(1)
        worker, _ = _start(
            [dask, "worker", address, "--nworkers", "2", "--nthreads", "1", "--no-dashboard"],
            r"Registered to",
            count=2,
        )
        procs.append(worker)
        times["--scheduler (2 workers)"] = _run([*bags, "--scheduler", address], "cluster")
    finally:
        for p in reversed(procs):
            p.terminate()
            p.wait(timeout=30)
    base = times["--jobs 1"]
    lines = [
        f"### speed_validate fleet: {BAGS} bags x {N / 1e6:g} M samples, frequency method, "
        "one run each (start-up included)",
        "",
        "| run | time [s] | M samples/s | speed-up vs --jobs 1 | largest process RSS [MB] |",
        "|---|---|---|---|---|",
    ]
    for (label, sec), rss in zip(times.items(), PEAK_RSS.values(), strict=True):
        lines.append(
            f"| {label} | {sec:.1f} | {total / sec / 1e6:.2f} | {base / sec:.2f} | {rss:.0f} |"
        )
    lines.append("")
    lines.append("(The cluster row's RSS is the client's only: its workers are not its children.)")
    return lines


if __name__ == "__main__":
    from sensorless_speed.docblocks import publish

    sys.exit(
        publish(
            main(),
            Path(__file__).resolve().parents[2] / "docs" / "validation.md",
            "python test/bench/bench_fleet.py",
        )
    )
