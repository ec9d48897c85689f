"""Many bags through speed_validate's per-bag work, on local cores or a dask.distributed cluster.

One code path for both: a ``distributed.LocalCluster`` of ``jobs`` worker
processes (one thread each, on loopback; its status page on a free loopback
port) or a ``Client`` on a running scheduler's address; each bag is one task that calls
:func:`validate_bag`, the same function a single-bag run of speed_validate
calls, so a fleet's rows equal the single-bag runs' rows. A bag that cannot
be validated becomes a row with ``bag`` and ``error`` (one line); the others go
on. Memory per worker is what one bag's streamed validation needs.
"""

from __future__ import annotations

import contextlib
import glob
import io
import logging
import os
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

#: Keys of a row in --json (with ``bag`` first).
ROW_KEYS = (
    "method",
    "samples",
    "omega_true_final",
    "omega_hat_final",
    "final_error",
    "rms_error",
    "settling_time_s",
    "settling_times_s",
    "excitation",
    "samples_rejected",
    "stamps_outlier",
    "resets",
    "runs",
    "angle_error_rms_deg",
    "angle_error_max_deg",
)


@dataclass(frozen=True)
class BagJob:
    """One bag's validation: what speed_validate's options say for it."""

    bag: str
    params: str | None
    methods: tuple[str, ...] | None
    roles: dict[str, str] = field(default_factory=dict)
    joint: str | None = None
    csv: str | None = None
    plot: str | None = None


@dataclass
class BagResult:
    """What came back for one bag: rows (or an error line), the notes, the sample count."""

    bag: str
    rows: list[dict] = field(default_factory=list)
    error: str | None = None
    notes: str = ""
    samples: int = 0
    seconds: float = 0.0

    def json_rows(self) -> list[dict]:
        if self.error is not None:
            return [{"bag": self.bag, "error": self.error}]
        return [{"bag": self.bag, **{k: r[k] for k in ROW_KEYS}} for r in self.rows]


def is_bag(path: Path) -> bool:
    """A rosbag2 directory (metadata.yaml or a storage file in it) or a storage file."""
    if path.is_file():
        return path.suffix in (".mcap", ".db3")
    if path.is_dir():
        return (path / "metadata.yaml").exists() or any(
            p.suffix in (".mcap", ".db3") for p in path.iterdir()
        )
    return False


def expand_bags(items: Iterable[str]) -> list[str]:
    """Bags named by paths, shell globs (also quoted) and folders of bags, in order, once each.

    A folder that is not a bag itself stands for the bags directly inside it
    (sorted by name). A name that matches nothing is kept: its row says why.
    """
    out: list[str] = []
    for item in items:
        matches = sorted(glob.glob(item)) if glob.has_magic(item) else [item]
        if not matches:
            out.append(item)
        for m in matches:
            p = Path(m)
            if p.is_dir() and not is_bag(p):
                inner = [str(c) for c in sorted(p.iterdir()) if is_bag(c)]
                out.extend(inner or [m])
            else:
                out.append(m)
    seen: set[str] = set()
    return [b for b in out if not (b in seen or seen.add(b))]


def validate_bag(job: BagJob) -> BagResult:
    """One bag through speed_validate's run (stream, estimate, metrics, CSV, plot); never raises.

    The notes that a single-bag run prints are returned in ``notes``.
    """
    from sensorless_speed.params import ParameterError

    from ..bag import BagError
    from . import bag_validation as sv

    t0 = time.perf_counter()
    result = BagResult(bag=job.bag)
    notes = io.StringIO()
    try:
        with contextlib.redirect_stderr(notes):
            motor, params, changes = sv.load_settings(Path(job.params) if job.params else None)
            methods = sv.resolve_methods(list(job.methods) if job.methods else None, params)
            v, summary = sv.run_bag(
                Path(job.bag),
                dict(job.roles),
                job.joint,
                motor,
                params,
                methods,
                changes,
                bool(job.csv),
            )
            try:
                sv._notes_after(v, summary)
                result.rows = v.rows
                result.samples = int(v.samples)
                if job.csv:
                    Path(job.csv).parent.mkdir(parents=True, exist_ok=True)
                    v.write_csv(Path(job.csv))
                if job.plot:
                    Path(job.plot).parent.mkdir(parents=True, exist_ok=True)
                    v.plot(Path(job.plot), title=job.bag)
            finally:
                v.close()
    except (BagError, ParameterError, OSError, ValueError) as exc:
        result.error = _one_line(exc)
    except Exception as exc:  # a bug or a library error: still one row, the fleet goes on
        result.error = f"{type(exc).__name__}: {_one_line(exc)}"
    result.notes = notes.getvalue()
    result.seconds = time.perf_counter() - t0
    return result


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


class Progress:
    """Bags done, samples/s and the time left: a bar on a terminal, plain lines otherwise."""

    def __init__(self, total: int, stream=None) -> None:
        self.total = total
        self.done = 0
        self.samples = 0
        self.t0 = time.perf_counter()
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    def update(self, result: BagResult) -> None:
        self.done += 1
        self.samples += result.samples
        elapsed = max(time.perf_counter() - self.t0, 1e-9)
        rate = self.samples / elapsed
        left = elapsed / self.done * (self.total - self.done)
        what = "failed" if result.error else f"{result.samples} samples"
        if self.tty:
            width = 30
            full = int(width * self.done / self.total)
            bar = "#" * full + "." * (width - full)
            self.stream.write(
                f"\r[{bar}] {self.done}/{self.total} bags, {rate / 1e6:.2f} M samples/s, "
                f"ETA {left:.0f} s "
            )
            if self.done == self.total:
                self.stream.write("\n")
        else:
            self.stream.write(
                f"speed_validate: {self.done}/{self.total} bags ({Path(result.bag).name}: "
                f"{what}), {rate / 1e6:.2f} M samples/s, ETA {left:.0f} s\n"
            )
        self.stream.flush()


def map_tasks(
    fn: Callable,
    items: list,
    workers: int | None = None,
    scheduler: str | None = None,
    on_result: Callable | None = None,
    on_error: Callable[[object, str], object] | None = None,
) -> list:
    """``[fn(item) for item in items]`` on a dask.distributed cluster, in the items' order.

    ``scheduler`` (an address such as ``tcp://127.0.0.1:8786``) uses a running
    cluster; otherwise a LocalCluster of ``workers`` processes (default: the
    number of cores) is started on loopback and closed at the end.
    ``on_result`` sees each result as it arrives; a task whose worker died
    gets ``on_error(item, message)`` as its result (the exception otherwise).
    """
    from distributed import Client, LocalCluster, as_completed

    if scheduler:
        client = Client(scheduler, timeout="20s")
        cluster = None
    else:
        n = workers or os.cpu_count() or 1
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            # its HTTP server (status, health) starts anyway: on loopback, a free port
            dashboard_address="127.0.0.1:0",
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
    try:
        name = getattr(fn, "__name__", "task")
        futures = {
            client.submit(fn, item, key=f"{name}-{k}", pure=False): k
            for k, item in enumerate(items)
        }
        results: list = [None] * len(items)
        for fut in as_completed(futures):
            k = futures[fut]
            try:
                res = fut.result()
            except Exception as exc:  # the worker died under the task
                if on_error is None:
                    raise
                res = on_error(items[k], f"worker lost: {_one_line(exc)}")
            results[k] = res
            if on_result is not None:
                on_result(res)
        return results
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_fleet(
    jobs: list[BagJob],
    workers: int | None = None,
    scheduler: str | None = None,
    on_result: Callable[[BagResult], None] | None = None,
) -> list[BagResult]:
    """:func:`validate_bag` for every job (:func:`map_tasks`); results in the jobs' order."""
    return map_tasks(
        validate_bag,
        jobs,
        workers,
        scheduler,
        on_result,
        on_error=lambda job, text: BagResult(bag=job.bag, error=text),
    )
