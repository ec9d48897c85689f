"""Offline reproduction of the paper's three experiments with every method.

    sensorless_reproduce [--out DIR] [--sample-rate HZ] [--scenario NAME ...] [--readme FILE]

Simulates each scenario, runs each estimator with the scenario's gain k over
the same samples, prints one Markdown table and writes one PNG per scenario
(speed, estimates, error: the layout of the paper's Figs. 1-3) and
``results.json`` into DIR. With ``--readme`` the table replaces the block
in that file's block of ``make reproduce`` (:mod:`sensorless_speed.docblocks`).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .docblocks import write_block
from .estimators import ESTIMATORS, estimate
from .metrics import format_table, summarize
from .params import DriveParams, EstimatorParams, MotorParams
from .plots import plot_estimates
from .scenarios import PAPER_SCENARIOS, make_scenario
from .simulate import simulate


def run(
    scenarios: list[str], methods: list[str], sample_rate: float, out: Path | None, seed: int = 0
) -> list[dict]:
    """Simulate, estimate and summarise; returns one row per (scenario, method)."""
    motor = MotorParams()
    rows = []
    for name in scenarios:
        sc = make_scenario(name)
        t0 = time.perf_counter()
        s = simulate(sc, motor, DriveParams(), sample_rate=sample_rate, seed=seed)
        print(
            f"[{name}] simulated {sc.duration:g} s at {sample_rate:g} Hz "
            f"in {time.perf_counter() - t0:.1f} s",
            file=sys.stderr,
        )
        estimates = {}
        for method in methods:
            params = EstimatorParams(method=method, gain=sc.gain)
            r = estimate(s.t, s.i_ab, s.v_ab, motor, params)
            estimates[method] = r.omega_hat
            m = summarize(s.t, r.omega_hat, s.omega, r.phi, sc.change_times())
            rows.append({"scenario": name, "method": method, "gain": sc.gain, **m.as_dict()})
        if out is not None:
            plot_estimates(
                out / f"{name}.png", s.t, estimates, s.omega, title=f"{name} (k = {sc.gain:g})"
            )
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="sensorless_reproduce", description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=None, help="folder for PNG figures and JSON")
    ap.add_argument("--sample-rate", type=float, default=1000.0, help="sample rate [Hz]")
    ap.add_argument(
        "--scenario",
        action="append",
        choices=PAPER_SCENARIOS + ("constant",),
        help="scenario to run (repeatable; default the paper's three)",
    )
    ap.add_argument(
        "--method",
        action="append",
        choices=list(ESTIMATORS),
        help="method to run (repeatable; default all)",
    )
    ap.add_argument("--readme", type=Path, default=None, help="README whose table to replace")
    args = ap.parse_args(argv)
    rows = run(
        list(args.scenario or PAPER_SCENARIOS),
        list(args.method or ESTIMATORS),
        args.sample_rate,
        args.out,
    )
    table = format_table(rows, first="scenario,method")
    print(table)
    if args.readme is not None and write_block(args.readme, "make reproduce", table):
        print(f"table updated: {args.readme}", file=sys.stderr)
    if args.out is not None:
        (args.out / "results.json").write_text(json.dumps(rows, indent=2) + "\n")
        print(f"figures and results.json written to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
