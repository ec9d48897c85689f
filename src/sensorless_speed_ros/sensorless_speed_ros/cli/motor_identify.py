"""motor_identify: a motor's R, L (L_d, L_q) and lambda_m from a recording of normal operation.

    motor_identify BAG --params FILE [--out FILE.yaml] [--topic ROLE=TOPIC ...]
                       [--joint NAME] [--use-truth]

No encoder and no test sequence: the speed is the suite's parameter-free
estimate (``frequency``, which needs only n_p), or with ``--use-truth`` the
recording's truth topic. The method (window chords of the active flux, the
rotor angle eliminated, the dead-time voltage fitted as a nuisance, the
speed fitted in the transients) is :mod:`sensorless_speed.identify`.

``--params`` names a params file whose ``speed_estimator`` section gives
``motor.n_p`` (required) and, optionally, values to hold fixed: any of
``motor.R``, ``motor.L`` (both inductances), ``motor.L_d``/``motor.L_q`` and
``motor.lambda_m`` that the file spells out; ``motor.scaling`` is copied.

Prints each parameter with its standard error and the operating points that
determined it, a line for each parameter the recording cannot determine
(with the operation that would), and writes ``--out`` (default
``<bag name>_motor.yaml`` in the current folder): a params file with a
``speed_estimator.ros__parameters.motor`` section that speed_estimator and
speed_validate take as it is, and, where the recording determines the
inverter's dead-time voltage (standard error within 20 %), an
``estimator.dead_time_voltage`` line for flux_pll's compensation. A parameter
that was not identified is left out of it (speed_estimator would then use its default: give it in
``--params``). Exit 0 when written, 2 with one line when the bag cannot
identify anything or cannot be read.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from sensorless_speed.config import load_params_file
from sensorless_speed.identify import (
    UNITS,
    Identification,
    IdentificationError,
    identify_recording,
)
from sensorless_speed.identify.params_file import format_value, missing_lines, params_text
from sensorless_speed.params import MotorParams, ParameterError

from ..bag import BagError, read_samples
from .speed_validate import add_topic_arguments, parse_topic_roles

#: Motor parameters that ``--params`` can hold fixed.
HOLDABLE = ("R", "L", "L_d", "L_q", "lambda_m")


def load_hold(path: Path) -> tuple[int, dict[str, float], str | None]:
    """(n_p, values to hold, scaling) from the ``speed_estimator`` section of a params file."""
    section = load_params_file(path, "speed_estimator")
    motor = section.get("motor") or {}
    if not isinstance(motor, dict) or "n_p" not in motor:
        raise ParameterError(
            f"{path}: speed_estimator.motor.n_p is required (the number of pole pairs)"
        )
    known = MotorParams.from_mapping(motor)  # checks the spelling and the values
    hold = {k: float(motor[k]) for k in HOLDABLE if k in motor}
    if ("L_d" in hold) != ("L_q" in hold):
        raise ParameterError(f"{path}: give motor.L_d and motor.L_q together (or motor.L)")
    return known.n_p, hold, motor.get("scaling")


def report(result: Identification) -> list[str]:
    """The lines printed for a result: a table, then refusals and notes."""
    rows = [("parameter", "value", "std error", "unit", "determined by")]
    for name in ("lambda_m", "R", "L_q", "L_d", "u_dt"):
        label = {"u_dt": "u_dt (dead time)", "L_q": "L_q" if result.salient else "L"}.get(
            name, name
        )
        if name in result.std_errors:
            v, se = result.values[name], result.std_errors[name]
            rel = f" ({100 * se / abs(v):.2g} %)" if v else ""
            rows.append(
                (label, format_value(v), f"{se:.2g}{rel}", UNITS[name], result.points[name])
            )
        elif name in result.held:
            rows.append((label, format_value(result.held[name]), "held", UNITS[name], "--params"))
    widths = [max(len(r[k]) for r in rows) for k in range(4)]
    lines = []
    for r in rows:
        lines.append("  ".join(c.ljust(w) for c, w in zip(r[:4], widths)) + "  " + r[4])
    lines.insert(1, "  ".join("-" * w for w in widths) + "  " + "-" * 13)
    lines += list(result.refused.values())
    lines += [f"note: {line}" for line in result.notes]
    return lines


def _truth_at(ns: np.ndarray, truth_ns: np.ndarray, truth_omega: np.ndarray) -> np.ndarray:
    """The recorded speed interpolated onto the sample stamps (held beyond its ends)."""
    order = np.argsort(truth_ns, kind="stable")
    return np.interp(ns.astype(float), truth_ns[order].astype(float), truth_omega[order])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="motor_identify", description=__doc__.split("\n")[0])
    ap.add_argument("bag", type=Path, help="rosbag2 directory (or .mcap/.db3 file)")
    ap.add_argument(
        "--params",
        type=Path,
        required=True,
        help="params file: speed_estimator.motor.n_p (required) and values to hold fixed",
    )
    ap.add_argument("--out", type=Path, help="params file to write (default <bag>_motor.yaml)")
    add_topic_arguments(ap)
    ap.add_argument(
        "--use-truth", action="store_true", help="take the speed from the recording's truth"
    )
    args = ap.parse_args(argv)
    prog = "motor_identify"
    roles = parse_topic_roles(args.topic, prog)
    if roles is None:
        return 2
    try:
        n_p, hold, scaling = load_hold(args.params)
    except ParameterError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    try:
        samples = read_samples(args.bag, roles, args.joint)
    except BagError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    if samples.warning:
        print(f"warning: {samples.warning}", file=sys.stderr)
    if samples.inputs != "current+voltage":
        print(f"{prog}: {args.bag}: no voltage in the bag (the method needs it)", file=sys.stderr)
        return 2
    if len(samples.ns) < 3:
        print(f"{prog}: {args.bag}: no current and voltage samples", file=sys.stderr)
        return 2
    truth = None
    if args.use_truth:
        if len(samples.truth_ns) == 0:
            print(f"{prog}: {args.bag}: --use-truth: the bag has no truth topic", file=sys.stderr)
            return 2
        truth = _truth_at(samples.ns, samples.truth_ns, samples.truth_omega)
    t = (samples.ns - samples.ns[0]).astype(float) * 1e-9
    print(
        f"{args.bag}: {len(t)} samples over {t[-1]:.3g} s; identifying "
        f"(n_p {n_p}{', held ' + ', '.join(sorted(hold)) if hold else ''})",
        file=sys.stderr,
    )
    t0 = time.perf_counter()
    try:
        result = identify_recording(t, samples.i_ab, samples.v_ab, n_p, truth, hold)
    except IdentificationError as exc:
        print(f"{prog}: {args.bag}: {exc}", file=sys.stderr)
        return 2
    elapsed = time.perf_counter() - t0
    for line in report(result):
        print(line)
    stem = Path(args.bag).name.removesuffix(".mcap").removesuffix(".db3")
    out = args.out or Path(f"{stem}_motor.yaml")
    header = [
        f"motor_identify {args.bag}: {result.windows} windows, {elapsed:.2f} s",
        *result.notes,
    ]
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(params_text(result, n_p, scaling, header))
    except OSError as exc:
        print(f"{prog}: cannot write {out}: {exc}", file=sys.stderr)
        return 2
    for line in missing_lines(result.motor_section(n_p, scaling)):
        print(f"note: {line}", file=sys.stderr)
    print(f"wrote {out} (identified in {elapsed:.2f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
