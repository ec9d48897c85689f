"""speed_validate: replay a bag through the estimators offline and report metrics.

    speed_validate BAG [BAG ...] [--params FILE] [--method M [M ...]] [--json OUT]
                       [--plot OUT.png|DIR] [--csv OUT.csv|DIR] [--topic ROLE=TOPIC ...]
                       [--joint NAME] [--jobs N] [--scheduler ADDRESS]

Reads motor/current_ab + motor/voltage_ab (paired by exact stamp) or
motor/samples_ab, and motor/joint_state (truth) when present; runs each method
through the same EstimationSession as the live speed_estimator node (same
stamps, same reset rule, vectorised core); prints a table (method, samples,
final omega, final omega_hat, final error, RMS error, settling time) and
optionally writes JSON, a PNG figure and a CSV with one row per sample: ``t``
(s from the bag's first sample), ``omega`` (the truth interpolated at that
stamp, empty outside the truth's time span or without truth), then per method
``omega_hat_<method>`` and ``variance_<method>`` (the running variance
reported with the estimate, (rad/s)^2).

Bags of another stack: ``--topic current=/drive/i_abc --topic voltage=/drive/u_ref
--topic truth=/joint_states`` names its topics by role (current, voltage,
samples, truth), ``--joint NAME`` the JointState entry of the rotor. Phase
values (frame_id ending in ``abc``) are Clarke-transformed as live. A bag with
current but no voltage runs the methods that need only the current
(``frequency``, ``frequency_rls``); the others end with exit code 2.

Metrics: "final" is the mean over the last second; error = omega - omega_hat
with the truth interpolated onto the sample times; settling times are
measured after the set-point changes of the scenario named in the params file
(motor_sim section), else from the start. Fields needing truth are null
without it. Exit code 2 with one line on any unusable input.

Several bags (paths, globs, folders of bags) make a fleet: each bag is one
task of :mod:`sensorless_speed_ros.cli.fleet` (the same per-bag run), on
``--jobs`` local worker processes (default: the cores) or on the
dask.distributed cluster at ``--scheduler``; one table with a ``bag`` column,
``--json`` a list of rows with ``bag`` (or ``bag`` and ``error``), ``--csv`` and
``--plot`` folders with a file per bag, progress on stderr; a broken bag is an
error row and the run goes on; exit 2 when any bag failed.

The bag is streamed (decoded in bounded steps, estimated in chunks, per-sample
results spilled to a temporary folder under $TMPDIR): memory stays bounded
whatever the bag's length, about 240 MB with the compiled kernel and 90 MB
without (docs/reference.md, Offline validation).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from sensorless_speed.estimators import ESTIMATORS
from sensorless_speed.metrics import angle_table, format_table
from sensorless_speed.params import ParameterError

from ..bag import BagError
from ..inputs import INPUTS, parse_roles
from .bag_validation import (  # noqa: F401 (handed on: the per-bag work, for speed_compare and tests)
    _check_methods,
    _notes_after,
    _notes_before,
    _notes_read,
    load_settings,
    resolve_methods,
    run_bag,
    validate,
)


def add_topic_arguments(ap: argparse.ArgumentParser) -> None:
    """``--topic ROLE=TOPIC`` (repeatable) and ``--joint NAME``: another stack's bag."""
    ap.add_argument(
        "--topic",
        action="append",
        default=[],
        metavar="ROLE=TOPIC",
        help=f"the bag's topic for a role: {', '.join(INPUTS)} (repeatable)",
    )
    ap.add_argument("--joint", help="JointState entry of the rotor when the truth has several")


def parse_topic_roles(items: list[str], prog: str) -> dict[str, str] | None:
    """``--topic ROLE=TOPIC`` arguments as a dict; None (after one line) when one is wrong."""
    try:
        return parse_roles(items)
    except ValueError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="speed_validate", description=__doc__.split("\n")[0])
    ap.add_argument(
        "bag",
        nargs="+",
        help="rosbag2 directories, .mcap/.db3 files, globs, or folders of bags",
    )
    ap.add_argument("--params", type=Path, help="params file (speed_estimator section)")
    ap.add_argument(
        "--method",
        action="extend",
        nargs="+",
        help=f"methods to run (one or more, repeatable) or 'all' ({', '.join(ESTIMATORS)})",
    )
    ap.add_argument("--json", type=Path, help="write the results as JSON")
    ap.add_argument("--plot", type=Path, help="write a PNG figure (a folder for several bags)")
    ap.add_argument("--csv", type=Path, help="write one row per sample (a folder for several bags)")
    ap.add_argument(
        "--jobs", type=int, help="worker processes for several bags (default: the cores)"
    )
    ap.add_argument(
        "--scheduler", help="run the bags on a dask.distributed cluster at this address"
    )
    add_topic_arguments(ap)
    args = ap.parse_args(argv)
    roles = parse_topic_roles(args.topic, "speed_validate")
    if roles is None:
        return 2
    try:
        motor, params, changes = load_settings(args.params)
        methods = resolve_methods(args.method, params)
    except ParameterError as exc:
        print(f"speed_validate: {exc}", file=sys.stderr)
        return 2
    if args.jobs is not None and args.jobs < 1:
        print(f"speed_validate: --jobs must be at least 1, got {args.jobs}", file=sys.stderr)
        return 2
    from .fleet import expand_bags

    bags = expand_bags(args.bag)
    if len(bags) > 1 or args.jobs is not None or args.scheduler:
        return _fleet(args, bags, roles)
    bag = Path(bags[0])
    try:
        v, summary = run_bag(
            bag, roles, args.joint, motor, params, methods, changes, bool(args.csv)
        )
    except BagError as exc:
        print(f"speed_validate: {exc}", file=sys.stderr)
        return 2
    try:
        _notes_after(v, summary)
        rows = v.rows
        est_s = sum(r["estimate_s"] for r in rows)
        print(
            f"{bag}: {v.samples} samples ({summary['source']}), "
            f"{summary['messages']} messages read in {summary['read_s']:.2f} s, "
            f"{len(methods)} method(s) estimated in {est_s:.2f} s",
            file=sys.stderr,
        )
        print(format_table(rows))
        angles = angle_table(rows)
        if angles:
            print("\n" + angles)
        if args.json:
            from .fleet import ROW_KEYS

            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(
                json.dumps([{k: r[k] for k in ROW_KEYS} for r in rows], indent=2) + "\n"
            )
        if args.csv:
            n = v.write_csv(args.csv)
            print(f"wrote {args.csv} ({n} rows)", file=sys.stderr)
        if args.plot:
            v.plot(args.plot, title=str(bag))
    finally:
        v.close()
    return 0


def _per_bag_files(folder: Path | None, bags: list[str], suffix: str) -> list[str | None]:
    """One file per bag in ``folder``: the bag's name (numbered where two names meet)."""
    if folder is None:
        return [None] * len(bags)
    names: dict[str, int] = {}
    out = []
    for bag in bags:
        stem = Path(bag).name.removesuffix(".mcap").removesuffix(".db3") or "bag"
        k = names.get(stem, 0)
        names[stem] = k + 1
        out.append(str(folder / (f"{stem}{suffix}" if k == 0 else f"{stem}_{k}{suffix}")))
    return out


def _fleet(args: argparse.Namespace, bags: list[str], roles: dict[str, str]) -> int:
    """Several bags (or --jobs/--scheduler): one table with a bag column, exit 2 if any failed."""
    from .fleet import BagJob, Progress, run_fleet

    csvs = _per_bag_files(args.csv, bags, ".csv")
    plots = _per_bag_files(args.plot, bags, ".png")
    jobs = [
        BagJob(
            bag=b,
            params=str(args.params) if args.params else None,
            methods=tuple(args.method) if args.method else None,
            roles=roles,
            joint=args.joint,
            csv=c,
            plot=p,
        )
        for b, c, p in zip(bags, csvs, plots, strict=True)
    ]
    where = args.scheduler or f"{args.jobs or os.cpu_count() or 1} local worker process(es)"
    print(f"speed_validate: {len(jobs)} bags on {where}", file=sys.stderr)
    progress = Progress(len(jobs))
    try:
        results = run_fleet(jobs, args.jobs, args.scheduler, on_result=progress.update)
    except (OSError, TimeoutError) as exc:
        print(f"speed_validate: cannot reach the cluster: {exc}", file=sys.stderr)
        return 2
    rows, failed = [], []
    for res in results:
        for line in res.notes.splitlines():
            print(f"{res.bag}: {line}", file=sys.stderr)
        if res.error is not None:
            failed.append(res)
        else:
            rows += [{"bag": res.bag, **r} for r in res.rows]
    if rows:
        print(format_table(rows, first="bag,method"))
        angles = angle_table(rows, first="bag,method")
        if angles:
            print("\n" + angles)
    for res in failed:
        print(f"{res.bag}: error: {res.error.removeprefix(res.bag + ': ')}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        doc = [row for res in results for row in res.json_rows()]
        args.json.write_text(json.dumps(doc, indent=2) + "\n")
    print(
        f"speed_validate: {len(results) - len(failed)} of {len(results)} bags validated",
        file=sys.stderr,
    )
    return 2 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
