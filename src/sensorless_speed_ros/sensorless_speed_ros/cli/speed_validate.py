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
import tempfile
from pathlib import Path

import numpy as np
from sensorless_speed.config import load_params_file
from sensorless_speed.estimators import ESTIMATORS, needs_voltage
from sensorless_speed.metrics import format_table
from sensorless_speed.params import EstimatorParams, MotorParams, ParameterError
from sensorless_speed.scenarios import scenario_from_mapping
from sensorless_speed.validation import Validation, validate_stream

from ..bag import BagError, BagSamples, IndexBroken, SampleStream, read_samples, stream_samples


def load_settings(path: Path | None) -> tuple[MotorParams, EstimatorParams, list[float] | None]:
    """Motor and estimator parameters (speed_estimator section) and change times."""
    if path is None:
        return MotorParams(), EstimatorParams(), None
    est = load_params_file(path, "speed_estimator")
    motor = MotorParams.from_mapping(est.get("motor"))
    params = EstimatorParams.from_mapping(est.get("estimator"))
    changes = None
    try:
        sim = load_params_file(path, "motor_sim")
    except ParameterError:
        sim = None
    if sim and isinstance(sim.get("scenario"), dict):
        changes = scenario_from_mapping(sim["scenario"]).change_times()
    return motor, params, changes


def _items(samples: BagSamples):
    yield "truth", samples.truth_ns, samples.truth_omega
    yield "samples", samples.ns, samples.i_ab, samples.v_ab


def validate(
    samples: BagSamples,
    motor: MotorParams,
    params: EstimatorParams,
    methods: list[str],
    change_times: list[float] | None = None,
    variances: dict[str, np.ndarray] | None = None,
    reset_jump_s: float = 0.5,
) -> tuple[list[dict], dict[str, np.ndarray], np.ndarray, np.ndarray | None]:
    """Run each method over the samples; rows of metrics, estimates, t and omega.

    The samples go through the live node's EstimationSession in recording
    order (:func:`sensorless_speed.validation.validate_stream`, in memory):
    outlier stamps are rejected and a confirmed jump of the stamps (a
    restart, a loop) resets the estimator, as live. Metrics are computed on
    the last run (after the last reset), with its own time origin; ``resets``
    and ``runs`` in each row say how many there were. The truth is matched run
    by run when it has as many runs as the samples. With ``variances`` (a dict
    to fill), the variance after every sample is stored there per method.
    ``omega`` is the truth interpolated onto the sample times (held beyond its
    first and last stamp); ``t`` is seconds from the bag's first sample.
    """
    v = validate_stream(
        _items(samples),
        motor,
        params,
        methods,
        change_times,
        reset_jump_s=reset_jump_s,
        variances=variances is not None,
    )
    try:
        t, estimates, omega, var = v.arrays()
        if variances is not None:
            variances.update(var)
        return v.rows, estimates, t, omega
    finally:
        v.close()


def _notes_before(stream: SampleStream) -> None:
    """The notes on what the bag holds that are known before the run."""
    if stream.current_only:
        print("note: inputs: current only (no voltage in the bag)", file=sys.stderr)
    for note in stream.ignored:
        print(f"note: ignoring topic {note}", file=sys.stderr)


def _notes_read(summary: dict) -> None:
    """The notes known once the bag was read: zero sequence, unpaired, malformed."""
    for label, key in (("current", "zero_current"), ("voltage", "zero_voltage")):
        if summary[key] is not None:
            print(
                f"note: phase {label}s (abc): largest zero-sequence part {summary[key]:.3g}",
                file=sys.stderr,
            )
    if summary["unpaired"]:
        print(
            f"note: {summary['unpaired']} current/voltage samples without a partner were skipped",
            file=sys.stderr,
        )
    if summary["malformed"]:
        print(f"note: {summary['malformed']} malformed batches were skipped", file=sys.stderr)


def run_bag(
    path: Path,
    roles: dict[str, str],
    joint: str | None,
    motor: MotorParams,
    params: EstimatorParams,
    methods: list[str],
    changes: list[float] | None,
    variances: bool,
) -> tuple[Validation, dict]:
    """Stream a bag through the methods (columns spilled to the temp folder).

    Returns the :class:`Validation` (close it) and the stream's summary. A bag
    whose index breaks part-way is read again from its complete messages; a
    bag that mixes pairs and batches is read whole (they are sorted by stamp).
    """

    def run(items) -> Validation:
        return validate_stream(
            items,
            motor,
            params,
            methods,
            changes,
            variances=variances,
            directory=tempfile.gettempdir(),
        )

    stream = stream_samples(path, roles, joint)
    try:
        _check_methods(stream, methods)
        _notes_before(stream)
        if stream.label == "pairs+batches":  # one timeline, sorted by stamp: read whole
            samples = read_samples(path, roles, joint)
            v = run(_items(samples))
            if samples.warning:
                print(f"warning: {samples.warning}", file=sys.stderr)
            return v, {k: getattr(samples, k) for k in stream.summary()}
        try:
            v = run(stream.items())
        except IndexBroken:  # read it again from its complete messages
            stream.close()
            stream = stream_samples(path, roles, joint, recovered=True)
            v = run(stream.items())
        if stream.warning_line:  # after the run: a bag with nothing usable gets one line
            print(f"warning: {stream.warning_line}", file=sys.stderr)
        return v, stream.summary()
    finally:
        stream.close()


def _check_methods(stream: SampleStream, methods: list[str]) -> None:
    """Drop (with a note) or refuse the methods that need a voltage the bag lacks."""
    if not stream.current_only:
        return
    need = [m for m in methods if needs_voltage(m)]
    if need and len(need) == len(methods):
        raise BagError(
            f"{stream.path}: current without voltage; method {need[0]} needs "
            "the voltage (frequency and frequency_rls run on the current alone)"
        )
    if need:
        print(f"note: no voltage in the bag: skipping {', '.join(need)}", file=sys.stderr)
        methods[:] = [m for m in methods if not needs_voltage(m)]


def add_topic_arguments(ap: argparse.ArgumentParser) -> None:
    """``--topic ROLE=TOPIC`` (repeatable) and ``--joint NAME``: another stack's bag."""
    ap.add_argument(
        "--topic",
        action="append",
        default=[],
        metavar="ROLE=TOPIC",
        help="the bag's topic for a role: current, voltage, samples, truth (repeatable)",
    )
    ap.add_argument("--joint", help="JointState entry of the rotor when the truth has several")


def parse_topic_roles(items: list[str], prog: str) -> dict[str, str] | None:
    """``--topic ROLE=TOPIC`` arguments as a dict; None (after one line) when one is wrong."""
    roles: dict[str, str] = {}
    for item in items:
        role, sep, topic = item.partition("=")
        if not sep or not topic or role not in ("current", "voltage", "samples", "truth"):
            print(
                f"{prog}: --topic {item!r}: use ROLE=TOPIC with ROLE one of current, "
                "voltage, samples, truth",
                file=sys.stderr,
            )
            return None
        roles[role] = topic
    return roles


def resolve_methods(names: list[str] | None, params: EstimatorParams) -> list[str]:
    """The methods to run: as named (``all`` for every one), else the params file's."""
    methods = list(names or [params.method])
    if "all" in methods:
        methods = list(ESTIMATORS)
    bad = [m for m in methods if m not in ESTIMATORS]
    if bad:
        raise ParameterError(f"unknown method {bad[0]!r} (known: {', '.join(ESTIMATORS)}, all)")
    return methods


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


def _notes_after(v: Validation, summary: dict) -> None:
    _notes_read(summary)
    if v.truth_cols is None:
        print(
            "note: no truth (motor/joint_state) in the bag: error metrics are null", file=sys.stderr
        )


if __name__ == "__main__":
    sys.exit(main())
