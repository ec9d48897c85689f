"""speed_validate: replay a bag through the estimators offline and report metrics.

    speed_validate BAG [--params FILE] [--method M [M ...]] [--json OUT] [--plot OUT.png]
                       [--csv OUT.csv] [--topic ROLE=TOPIC ...] [--joint NAME]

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
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from sensorless_speed.config import load_params_file
from sensorless_speed.estimators import ESTIMATORS, needs_voltage
from sensorless_speed.metrics import format_table, summarize
from sensorless_speed.params import EstimatorParams, MotorParams, ParameterError
from sensorless_speed.scenarios import scenario_from_mapping
from sensorless_speed.session import EstimationSession

from ..bag import BagError, BagSamples, read_samples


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


def _runs(ns: np.ndarray, jump_ns: int) -> list[int]:
    """Start indices of the runs of a stamp sequence in recording order (jumps back)."""
    if ns.shape[0] < 2:
        return [0]
    back = np.flatnonzero(np.diff(ns) < -jump_ns) + 1
    return [0, *back.tolist()]


def _truth_on(samples: BagSamples, t0_ns: int, starts: list[int], jump_ns: int):
    """The truth interpolated onto the samples, run by run; (omega, inside) or (None, None)."""
    if samples.truth_ns.shape[0] < 2:
        return None, None
    ns = samples.ns
    t = (ns - t0_ns) / 1e9
    truth_starts = _runs(samples.truth_ns, jump_ns)
    if len(truth_starts) != len(starts):  # runs do not match: one timeline
        truth_starts, starts = [0], [0]
    omega = np.empty(ns.shape[0])
    inside = np.zeros(ns.shape[0], dtype=bool)
    bounds = [*starts, ns.shape[0]]
    tbounds = [*truth_starts, samples.truth_ns.shape[0]]
    for k in range(len(starts)):
        sl = slice(bounds[k], bounds[k + 1])
        tn = samples.truth_ns[tbounds[k] : tbounds[k + 1]]
        tw = samples.truth_omega[tbounds[k] : tbounds[k + 1]]
        tt = (tn - t0_ns) / 1e9
        order = np.argsort(tt, kind="stable")
        omega[sl] = np.interp(t[sl], tt[order], tw[order])
        inside[sl] = (t[sl] >= tt.min()) & (t[sl] <= tt.max())
    return omega, inside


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
    order: outlier stamps are rejected and a confirmed jump of the stamps (a
    restart, a loop) resets the estimator, as live. Metrics are computed on
    the last run (after the last reset), with its own time origin; ``resets``
    and ``runs`` in each row say how many there were. The truth is matched run
    by run when it has as many runs as the samples. With ``variances`` (a dict
    to fill), the variance after every sample is stored there per method.
    ``omega`` is the truth interpolated onto the sample times (held beyond its
    first and last stamp); ``t`` is seconds from the bag's first sample.
    """
    t0_ns = int(samples.ns[0])
    t = (samples.ns - t0_ns) / 1e9
    rows, estimates = [], {}
    omega = inside = None
    for method in methods:
        session = EstimationSession(motor, params.with_method(method), reset_jump_s=reset_jump_s)
        session.estimator.track_variance = variances is not None
        c0 = time.perf_counter()
        out = session.process(samples.ns, samples.i_ab, samples.v_ab)
        cpu = time.perf_counter() - c0
        w_hat = out.batch.omega_hat
        estimates[method] = w_hat
        if variances is not None:
            variances[method] = out.batch.variance_series
        starts = [0, *session.reset_at]
        if omega is None:
            omega, inside = _truth_on(samples, t0_ns, starts, int(reset_jump_s * 1e9))
        seg = slice(starts[-1], None)
        t_seg = (samples.ns[seg] - samples.ns[starts[-1]]) / 1e9
        if omega is not None:
            keep = inside[seg]
            m = summarize(
                t_seg[keep],
                w_hat[seg][keep],
                omega[seg][keep],
                out.batch.phi[seg][keep],
                change_times,
            )
        else:
            m = summarize(t_seg, w_hat[seg], None, out.batch.phi[seg], change_times)
        row = {"method": method, **m.as_dict()}
        row.update(
            {
                "samples": int(t.shape[0]),
                "samples_rejected": session.samples_rejected,
                "stamps_outlier": session.stamps_outlier,
                "resets": session.resets,
                "runs": len(starts),
                "estimate_s": cpu,
            }
        )
        rows.append(row)
    return rows, estimates, t, omega


def write_csv(
    path: Path,
    t: np.ndarray,
    omega: np.ndarray | None,
    estimates: dict[str, np.ndarray],
    variances: dict[str, np.ndarray],
) -> None:
    """One row per sample: t, omega (empty where unknown), omega_hat_<m>, variance_<m>."""
    cols = {"t": t, "omega": np.full(t.shape, np.nan) if omega is None else omega}
    for m, w in estimates.items():
        cols[f"omega_hat_{m}"] = w
        cols[f"variance_{m}"] = variances[m]
    text = [np.char.mod("%.17g", np.asarray(c, dtype=float)) for c in cols.values()]
    text = [
        np.where(np.isnan(np.asarray(c, dtype=float)), "", s) for c, s in zip(cols.values(), text)
    ]
    lines = [",".join(cols)]
    lines += [",".join(row) for row in zip(*(s.tolist() for s in text))]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="speed_validate", description=__doc__.split("\n")[0])
    ap.add_argument("bag", type=Path, help="rosbag2 directory (or .mcap/.db3 file)")
    ap.add_argument("--params", type=Path, help="params file (speed_estimator section)")
    ap.add_argument(
        "--method",
        action="extend",
        nargs="+",
        help=f"methods to run (one or more, repeatable) or 'all' ({', '.join(ESTIMATORS)})",
    )
    ap.add_argument("--json", type=Path, help="write the results as JSON")
    ap.add_argument("--plot", type=Path, help="write a PNG figure")
    ap.add_argument("--csv", type=Path, help="write one row per sample (t, omega, estimates)")
    ap.add_argument(
        "--topic",
        action="append",
        default=[],
        metavar="ROLE=TOPIC",
        help="the bag's topic for a role: current, voltage, samples, truth (repeatable)",
    )
    ap.add_argument("--joint", help="JointState entry of the rotor when the truth has several")
    args = ap.parse_args(argv)
    roles: dict[str, str] = {}
    for item in args.topic:
        role, sep, topic = item.partition("=")
        if not sep or not topic or role not in ("current", "voltage", "samples", "truth"):
            print(
                f"speed_validate: --topic {item!r}: use ROLE=TOPIC with ROLE one of current, "
                "voltage, samples, truth",
                file=sys.stderr,
            )
            return 2
        roles[role] = topic
    try:
        motor, params, changes = load_settings(args.params)
    except ParameterError as exc:
        print(f"speed_validate: {exc}", file=sys.stderr)
        return 2
    methods = args.method or [params.method]
    if "all" in methods:
        methods = list(ESTIMATORS)
    bad = [m for m in methods if m not in ESTIMATORS]
    if bad:
        print(
            f"speed_validate: unknown method {bad[0]!r} (known: {', '.join(ESTIMATORS)}, all)",
            file=sys.stderr,
        )
        return 2
    try:
        samples = read_samples(args.bag, roles, args.joint)
    except BagError as exc:
        print(f"speed_validate: {exc}", file=sys.stderr)
        return 2
    if samples.warning:
        print(f"warning: {samples.warning}", file=sys.stderr)
    if samples.inputs == "current":
        need = [m for m in methods if needs_voltage(m)]
        if need and len(need) == len(methods):
            print(
                f"speed_validate: {args.bag}: current without voltage; method {need[0]} needs "
                "the voltage (frequency and frequency_rls run on the current alone)",
                file=sys.stderr,
            )
            return 2
        if need:
            print(f"note: no voltage in the bag: skipping {', '.join(need)}", file=sys.stderr)
            methods = [m for m in methods if not needs_voltage(m)]
        print("note: inputs: current only (no voltage in the bag)", file=sys.stderr)
    for label, z in (("current", samples.zero_current), ("voltage", samples.zero_voltage)):
        if z is not None:
            print(
                f"note: phase {label}s (abc): largest zero-sequence part {z:.3g}", file=sys.stderr
            )
    for note in samples.ignored_topics:
        print(f"note: ignoring topic {note}", file=sys.stderr)
    if samples.unpaired:
        print(
            f"note: {samples.unpaired} current/voltage samples without a partner were skipped",
            file=sys.stderr,
        )
    if samples.malformed:
        print(f"note: {samples.malformed} malformed batches were skipped", file=sys.stderr)
    if samples.truth_ns.shape[0] < 2:
        print(
            "note: no truth (motor/joint_state) in the bag: error metrics are null", file=sys.stderr
        )
    variances: dict[str, np.ndarray] | None = {} if args.csv else None
    rows, estimates, t, omega = validate(samples, motor, params, methods, changes, variances)
    est_s = sum(r["estimate_s"] for r in rows)
    print(
        f"{args.bag}: {samples.ns.shape[0]} samples ({samples.source}), "
        f"{samples.messages} messages read in {samples.read_s:.2f} s, "
        f"{len(methods)} method(s) estimated in {est_s:.2f} s",
        file=sys.stderr,
    )
    print(format_table(rows))
    if args.json:
        keep = (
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
        )
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps([{k: r[k] for k in keep} for r in rows], indent=2) + "\n")
    if args.csv:
        if omega is not None:  # the truth is known only within its own time span
            span = (samples.ns >= samples.truth_ns.min()) & (samples.ns <= samples.truth_ns.max())
            omega = np.where(span, omega, np.nan)
        write_csv(args.csv, t, omega, estimates, variances)
        print(f"wrote {args.csv} ({t.shape[0]} rows)", file=sys.stderr)
    if args.plot:
        from sensorless_speed.plots import plot_estimates

        plot_estimates(args.plot, t, estimates, omega, title=str(args.bag))
    return 0


if __name__ == "__main__":
    sys.exit(main())
