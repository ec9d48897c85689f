"""speed_compare: every method on every shipped bag and on generated cases, side by side.

    speed_compare [--out docs/compare] [--readme docs/results.md] [--bags bags]
                  [--jobs N] [--scheduler ADDRESS]

Each case and each bag is one task: in this process (``--jobs 1``, the default)
or on speed_validate's fleet machinery (a dask LocalCluster of ``--jobs``
processes, or the cluster at ``--scheduler``); the rows are the same.

Cases beyond the paper's three (simulated at 1 kHz, Table 1 motor, open-loop drive):
matched voltage (A0 = 24.5 V at xi0 = 60 rad/s), a load-torque step, slow and fast
speed ramps, low speed (2 % of the paper's), and estimator parameter mismatch
(R x0.5/x1.5, L x0.8/x1.2, lambda_m x0.9/x1.1; the motor keeps the true values).
FOC cases (sensored field-oriented control at 4 kHz) come from their params files
in config/ (``foc_*.yaml``: plant, drive, scenario and estimator settings), the
Table 1 motor's also with PWM and 2 us dead time, the salient motor's also with a
ZOH converter instead of PWM.
Writes compare.md and compare.json, a bar chart of the final errors and a map of the
paper method's steady-state bias over operating points with its closed form, and
replaces the block of ``make compare`` in docs/results.md with the table
(:mod:`sensorless_speed.docblocks`).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from sensorless_speed.cases import CASE_WINDOWS, FOC_CASES, TRUE, cases
from sensorless_speed.docblocks import write_block
from sensorless_speed.estimators import ESTIMATORS, estimate
from sensorless_speed.metrics import format_table, summarize, window_errors
from sensorless_speed.params import DriveParams, EstimatorParams, ParameterError
from sensorless_speed.plots import plot_drive, plot_estimates
from sensorless_speed.regression import paper_steady_state_estimate
from sensorless_speed.scenarios import constant
from sensorless_speed.simulate import drive_mode, recorded_voltage_delay, simulate

from .bag_validation import load_settings, run_bag


def _row(case, method, t, w_hat, omega, phi, changes, cpu_s) -> dict:
    m = summarize(t, w_hat, omega, phi, changes)
    tail = t >= t[-1] - 2.0
    noise = float(np.std((omega - w_hat)[tail])) if omega is not None else None
    rel = (
        abs(m.final_error) / abs(m.omega_true_final)
        if m.final_error is not None and m.omega_true_final
        else None
    )
    return {
        "case": case,
        "method": method,
        "samples": m.samples,
        "omega_true_final": m.omega_true_final,
        "omega_hat_final": m.omega_hat_final,
        "final_error": m.final_error,
        "relative_error": rel,
        "rms_error": m.rms_error,
        "settling_time_s": m.settling_time_s,
        "noise_rms": noise,
        "cpu_ns_per_sample": 1e9 * cpu_s / max(m.samples, 1),
    }


def run_case(task: tuple[str, list[str], str, str | None]) -> list[dict]:
    """One generated case: (name, methods, config folder, plot folder or None) -> rows."""
    name, methods, config_dir, out = task
    sc, drive, est_motor, plant, rate, seed = cases(Path(config_dir))[name]
    out_dir = Path(out) if out is not None else None
    rows = []
    t0 = time.perf_counter()
    s = simulate(sc, plant, drive, sample_rate=rate, seed=seed)
    if out_dir is not None and name in FOC_CASES:
        plot_drive(out_dir / f"{name}_drive.png", s, plant, title=f"{name}: {drive.converter}")
    print(
        f"  case {name}: simulated {sc.duration:g} s in {time.perf_counter() - t0:.1f} s",
        file=sys.stderr,
        flush=True,
    )
    # the recorded voltage's delay is the record's, not a setting: given as a user would
    delay = recorded_voltage_delay(drive_mode(drive, sc), rate)
    runs = [(m, EstimatorParams(method=m, voltage_delay=delay)) for m in methods]
    if drive.mode == "foc" and drive.dead_time > 0.0:
        # the model-based methods given the inverter's dead-time voltage
        # (estimator.dead_time_voltage, which motor_identify estimates): here in closed
        # form, u_dc t_dead f_s
        u_dt = drive.u_dc * drive.dead_time * rate
        for m in ("flux_pll", "hybrid"):
            if m in methods:
                p = EstimatorParams(method=m, dead_time_voltage=u_dt, voltage_delay=delay)
                runs.append((f"{m}, u_dt {u_dt:.3g} V", p))
    tracked = {}
    for label, p in runs:
        c0 = time.perf_counter()
        try:
            r = estimate(s.t, s.i_ab, s.v_ab, est_motor, p)
        except ParameterError:  # a model-based method on a motor without a magnet: no row
            continue
        cpu = time.perf_counter() - c0
        rows.append(_row(name, label, s.t, r.omega_hat, s.omega, r.phi, sc.change_times(), cpu))
        if name in CASE_WINDOWS:
            win, floor = CASE_WINDOWS[name]
            rows[-1]["windows"] = window_errors(s.t, r.omega_hat, s.omega, win, floor)
            rows[-1]["windows_mean"] = window_errors(
                s.t, r.omega_hat, s.omega, win, floor, est_motor.n_p
            )
            if label in ("frequency", "frequency_rls", "flux_pll") or label.startswith("hybrid"):
                tracked[label] = r.omega_hat
    if out_dir is not None and tracked:
        title = f"{name}: default estimator settings"
        plot_estimates(out_dir / f"{name}_estimates.png", s.t, tracked, s.omega, title=title)
    return rows


def run_bag_case(task: tuple[str, str, list[str]]) -> list[dict]:
    """Every method on one bag (bag, config folder, methods), streamed as speed_validate does."""
    bag_path, config_dir, methods = task
    bag = Path(bag_path)
    params = Path(config_dir) / f"{bag.name}.yaml"
    motor, est, changes = load_settings(params if params.is_file() else None)
    v, _ = run_bag(bag, {}, None, motor, est, list(methods), changes, False)
    rows = []
    try:
        for r in v.rows:
            final, truth = r["final_error"], r["omega_true_final"]
            rows.append(
                {
                    "case": f"bag {bag.name}",
                    "method": r["method"],
                    "samples": r["samples"],
                    "omega_true_final": truth,
                    "omega_hat_final": r["omega_hat_final"],
                    "final_error": final,
                    "relative_error": abs(final) / abs(truth)
                    if final is not None and truth
                    else None,
                    "rms_error": r["rms_error"],
                    "settling_time_s": r["settling_time_s"],
                    "noise_rms": v.tail_noise(r["method"]),
                    "cpu_ns_per_sample": 1e9 * r["estimate_s"] / max(r["samples"], 1),
                }
            )
    finally:
        v.close()
    return rows


def _map(fn, tasks: list, jobs: int, scheduler: str | None) -> list:
    """The tasks in this process (one job, no cluster) or on the fleet's machinery."""
    if jobs == 1 and not scheduler:
        return [fn(task) for task in tasks]
    from .fleet import map_tasks

    return map_tasks(fn, tasks, jobs, scheduler)


def run_cases(
    methods: list[str],
    config_dir: Path = Path("config"),
    out: Path | None = None,
    jobs: int = 1,
    scheduler: str | None = None,
) -> list[dict]:
    """Every generated case (:func:`cases`), one task each; rows in the cases' order."""
    tasks = [
        (name, list(methods), str(config_dir), None if out is None else str(out))
        for name in cases(config_dir)
    ]
    return [row for rows in _map(run_case, tasks, jobs, scheduler) for row in rows]


def run_bags(
    bag_dir: Path,
    config_dir: Path,
    methods: list[str],
    jobs: int = 1,
    scheduler: str | None = None,
) -> list[dict]:
    """Every method on every bag in ``bag_dir``, one task a bag (its last run's metrics)."""
    bags = sorted(p for p in bag_dir.iterdir() if (p / "metadata.yaml").is_file())
    tasks = [(str(b), str(config_dir), list(methods)) for b in bags]
    return [row for rows in _map(run_bag_case, tasks, jobs, scheduler) for row in rows]


COLUMNS = (
    ("final error [rad/s]", "final_error", ".3g"),
    ("relative", "relative_error", ".1e"),
    ("RMS error", "rms_error", ".3g"),
    ("settling [s]", "settling_time_s", ".2f"),
    ("noise RMS", "noise_rms", ".2g"),
    ("CPU [ns/sample]", "cpu_ns_per_sample", ".0f"),
)


def table(rows: list[dict]) -> str:
    return format_table(rows, first="case,method", columns=COLUMNS)


def windows_table(rows: list[dict], key: str = "windows") -> str:
    """Largest relative error per window of each FOC case (CASE_WINDOWS); ``key``
    "windows_mean": against the truth's mean over one electrical period."""
    out = ["| case | method | largest relative error per window |", "|---|---|---|"]
    for r in rows:
        if key in r:
            vals = ", ".join(f"{k} {v:.1e}" for k, v in r[key].items())
            out.append(f"| {r['case']} | {r['method']} | {vals} |")
    return "\n".join(out)


def foc_bias_points() -> list[dict]:
    """Steady-state bias of ``paper`` under FOC (Table 1 motor, i_d = 0) over speed and load.

    The paper's gain is in regressor units; k = 20 / mean(phi^2) gives every
    point the same 20/s bandwidth, so each converges within its 1.5 s.
    """
    from sensorless_speed.motors import TABLE_1_FOC
    from sensorless_speed.regression import paper_regression

    pts = []
    for w in (10.0, 20.0, 30.0, 40.0):
        for tau in (0.2, 0.5, 1.0, 2.0):
            sc = constant(
                duration=1.5,
                drive="foc",
                speed_times=(0.0,),
                speed_values=(w,),
                load_times=(0.0,),
                load_values=(tau,),
            )
            s = simulate(sc, replace(TRUE, tau_l=0.0), TABLE_1_FOC, sample_rate=4000.0)
            tail = s.t > 1.0
            psi, phi = paper_regression(*s.i_ab[tail].T, *s.v_ab[tail].T, TRUE)
            gain = 20.0 / float(np.mean(phi * phi))
            r = estimate(s.t, s.i_ab, s.v_ab, TRUE, EstimatorParams(method="paper", gain=gain))
            pts.append(
                {
                    "drive": "foc",
                    "tau_l": tau,
                    "omega_ref": w,
                    "omega": float(np.mean(s.omega[tail])),
                    "omega_hat": float(np.mean(r.omega_hat[s.t > 1.3])),
                    "closed_form": float(np.sum(phi * psi) / np.sum(phi * phi)),
                }
            )
    return pts


def bias_map(path: Path) -> list[dict]:
    """Steady-state bias of ``paper`` over A0, xi0 and load, with the closed form;
    a second panel under FOC over speed and load torque."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = []
    for tau in (0.01, 0.5):
        for xi0 in (20.0, 40.0, 60.0, 80.0):
            for ratio in (0.8, 1.0, 1.05, 1.25, 1.5, 2.0, 2.5):
                a0 = ratio * TRUE.lambda_m * xi0
                sc = constant(xi0=xi0, duration=10.0)
                s = simulate(sc, replace(TRUE, tau_l=tau), DriveParams(A0=a0), sample_rate=500.0)
                r = estimate(s.t, s.i_ab, s.v_ab, TRUE, EstimatorParams(method="paper"))
                tail = s.t > 9.0
                w = float(np.mean(s.omega[tail]))
                if abs(w - xi0 / TRUE.n_p) > 1e-3 * w:
                    continue  # the open-loop drive lost synchronism here
                cf = float(np.mean(paper_steady_state_estimate(s.i_ab[tail], s.v_ab[tail], TRUE)))
                pts.append(
                    {
                        "tau_l": tau,
                        "xi0": xi0,
                        "A0": a0,
                        "ratio": ratio,
                        "omega": w,
                        "omega_hat": float(np.mean(r.omega_hat[tail])),
                        "closed_form": cf,
                    }
                )
    foc = foc_bias_points()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 4.2), gridspec_kw={"width_ratios": [3, 2]})
    for tau, marker in ((0.01, "o"), (0.5, "s")):
        for xi0 in (20.0, 40.0, 60.0, 80.0):
            sel = [p for p in pts if p["tau_l"] == tau and p["xi0"] == xi0]
            if not sel:
                continue
            x = [p["ratio"] for p in sel]
            ax.plot(
                x,
                [100 * (p["omega_hat"] / p["omega"] - 1) for p in sel],
                marker=marker,
                ls="-" if tau == 0.01 else ":",
                label=f"xi0 {xi0:g}, tau_l {tau:g}",
            )
            ax.plot(x, [100 * (p["closed_form"] / p["omega"] - 1) for p in sel], "k+", ms=9)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xlabel(r"voltage ratio $A_0 / (\lambda_m \xi_0)$")
    ax.set_ylabel(r"bias of paper: $\hat\omega/\omega - 1$ [%]")
    ax.set_title("paper method in steady state (lines: estimator; +: closed form)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    for w in sorted({p["omega_ref"] for p in foc}):
        sel = [p for p in foc if p["omega_ref"] == w]
        x = [p["tau_l"] for p in sel]
        ax2.plot(
            x, [100 * (p["omega_hat"] / p["omega"] - 1) for p in sel], "o-", label=f"{w:g} rad/s"
        )
        ax2.plot(x, [100 * (p["closed_form"] / p["omega"] - 1) for p in sel], "k+", ms=9)
    ax2.axhline(0, color="k", lw=0.8)
    ax2.set_xlabel("load torque [N m]")
    ax2.set_title("under FOC (Table 1 motor, i_d = 0)")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return pts + foc


def bar_chart(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in rows if r["method"] in ESTIMATORS]  # the variants are in the tables
    case_names = list(dict.fromkeys(r["case"] for r in rows))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    fig, ax = plt.subplots(figsize=(11, 4.5))
    width = 0.8 / len(methods)
    for k, m in enumerate(methods):
        vals = []
        for c in case_names:
            r = next((x for x in rows if x["case"] == c and x["method"] == m), None)
            # no row: the method refused the case (a model-based one without a magnet)
            vals.append(max(r["relative_error"] or 1e-12, 1e-12) if r else np.nan)
        ax.bar(np.arange(len(case_names)) + k * width, vals, width, label=m)
    ax.set_yscale("log")
    ax.set_xticks(np.arange(len(case_names)) + 0.4 - width / 2)
    ax.set_xticklabels(case_names, rotation=40, ha="right", fontsize=8)
    ax.set_ylabel("|final error| / omega")
    ax.axhline(1e-4, color="k", ls=":", lw=0.8)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def update_readme(readme: Path, text: str) -> bool:
    """The tables into ``readme``'s block of ``make compare``; False without one."""
    return write_block(readme, "make compare", text)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="speed_compare", description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=Path("docs/compare"))
    ap.add_argument("--readme", type=Path, default=Path("docs/results.md"))
    ap.add_argument("--bags", type=Path, default=Path("bags"))
    ap.add_argument("--config", type=Path, default=Path("config"))
    ap.add_argument(
        "--jobs", type=int, default=1, help="worker processes for the cases (dask; default 1)"
    )
    ap.add_argument("--scheduler", help="run the cases on the dask cluster at this address")
    args = ap.parse_args(argv)
    methods = list(ESTIMATORS)
    args.out.mkdir(parents=True, exist_ok=True)
    jobs, sched = max(args.jobs, 1), args.scheduler
    rows = run_bags(args.bags, args.config, methods, jobs, sched) if args.bags.is_dir() else []
    rows += run_cases(methods, args.config, args.out, jobs, sched)
    md = table(rows)
    md += (
        "\n\nLargest |omega_hat - omega| / max(|omega|, floor) in the windows of the FOC"
        " cases, default estimator settings (no gain): idle/load/speed steps: idle 0.5-1 s,"
        " 1.5-2 s after the load step at 1 s, 2.5 s to the end after the speed step at 2 s;"
        " ramps: from 0.2 s after each ramp starts and ends, floor 0.1 pu; robot joint: idle"
        " 0.2-0.5 s, from 15 ms after the load step (0.5 s) and the speed step (0.8 s), the"
        " last 0.2 s; traction bench (dynamometer, 1 pu 314.16 rad/s, floor 0.1 pu): from"
        " 20 ms and 100 ms after each torque step and ramp corner, the ramps from 0.2 s after"
        " they start, the torque ramp, the idles (windows named by label, cases.py)."
        " Rows `flux_pll, u_dt ... V` and `hybrid, u_dt ... V`: the model-based methods given"
        " the inverter's dead-time voltage (estimator.dead_time_voltage, here u_dc t_dead"
        " f_s; motor_identify estimates it), on the FOC cases with dead time:\n\n"
        + windows_table(rows)
    )
    md += (
        "\n\nThe same windows against the truth's mean over one electrical period"
        " (metrics.period_mean, over the time the rotor takes to turn one electrical"
        " revolution: the speed a drive means, without the ripple that sensor offsets and"
        " dead time put on a light rotor), on the samples whose period lies"
        " inside the window (nan: none, near zero speed):\n\n" + windows_table(rows, "windows_mean")
    )
    (args.out / "compare.md").write_text(md + "\n")
    bar_chart(rows, args.out / "final_error.png")
    pts = bias_map(args.out / "bias.png")
    (args.out / "compare.json").write_text(json.dumps({"rows": rows, "bias": pts}, indent=1))
    print(md)
    import os

    rel = os.path.relpath(args.out, args.readme.parent) if args.readme else str(args.out)
    block = (
        f"{md}\n\n![final errors]({rel}/final_error.png)\n"
        f"![bias of the paper method]({rel}/bias.png)"
    )
    if args.readme.is_file() and update_readme(args.readme, block):
        print(f"README table updated: {args.readme}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
