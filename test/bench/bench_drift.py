"""Online identification following a warming motor: lambda_m and R through a 60-K ramp.

    python test/bench/bench_drift.py      (also part of make bench)

The IPM of config/foc_idle_load_step_ipm.yaml in ordinary operation (speed-reference
and load steps at random times, scenarios.random_steps) while its winding and magnets
warm by 60 K over 60 s (copper +0.393 %/K, NdFeB -0.12 %/K: sensorless_speed.thermal);
the drive keeps its cold model. OnlineIdentifier (the speed_estimator's
``identify.online``, run here in the caller, fits every 2 s) on windows of 10 s (the
default) and 5 s, lambda_m and R constant over the window or drifting (the default):
each fit's lambda_m and R against the motor's at the fit's time (what the estimator is
handed), after the first full window; and flux_pll given the cold, the online and the
true model.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
from sensorless_speed.cases import unknown_drive_case
from sensorless_speed.identify.online import OnlineIdentifier, OnlineOptions
from sensorless_speed.scenarios import random_steps
from sensorless_speed.simulate import simulate
from sensorless_speed.thermal import motor_at

CONFIG = Path(__file__).resolve().parents[2] / "config"
DURATION = 60.0
RISE = 60.0


def record(seed: int = 0):
    motor, drive, _, rate = unknown_drive_case(CONFIG / "foc_idle_load_step_ipm.yaml", seed)
    scenario = replace(
        random_steps(seed, duration=DURATION, speed_steps=24, load_steps=16),
        winding_rise_times=(0.0, DURATION),
        winding_rise_values=(0.0, RISE),
        magnet_rise_times=(0.0, DURATION),
        magnet_rise_values=(0.0, RISE),
    )
    return simulate(scenario, motor, drive, rate, seed=seed), motor, drive, scenario


def follow(s, motor, scenario, window_s: float, drift: bool, chunk_s: float = 0.05) -> list[tuple]:
    """(t of the fit, lambda_m, R or NaN, the model handed over) for every fit."""
    # configured with the cold model: what a fit does not determine stays at it
    oi = OnlineIdentifier(motor, OnlineOptions(window_s=window_s, drift=drift))
    rate = 1.0 / float(np.median(np.diff(s.t)))
    step = max(1, int(round(chunk_s * rate)))
    out = []
    for k in range(0, len(s.t), step):
        sl = slice(k, k + step)
        oi.add(s.t[sl], s.i_ab[sl], s.v_ab[sl])
        if oi.poll() and oi.result is not None:
            d = oi.determined()
            t_end = float(s.t[min(k + step, len(s.t)) - 1])
            out.append((t_end, d.get("lambda_m", np.nan), d.get("R", np.nan), oi.model()))
    return out


def flux_pll_runs(s, motor, drive, scenario, fits, chunk_s: float = 0.05) -> list[str]:
    """flux_pll given the cold model, the online fits' (each from the sample after its
    fit), and the warm motor's own at every chunk: speed and angle errors after the
    first window."""
    from sensorless_speed.estimators import make_estimator
    from sensorless_speed.params import EstimatorParams

    u_dt = drive.u_dc * drive.dead_time / float(np.median(np.diff(s.t)))  # u_dc t_dead / T_s
    params = EstimatorParams(method="flux_pll", dead_time_voltage=u_dt)
    rate = 1.0 / float(np.median(np.diff(s.t)))
    step = max(1, int(round(chunk_s * rate)))
    lines = [
        "",
        "flux_pll (dead-time voltage given) over the same record, from 10 s on, where the",
        "speed holds (|d omega/dt| < 1 rad/s^2): its speed error (rms, % of the mean speed)",
        "and electrical angle error (mean and rms) with the cold model, the online fits'",
        "(10-s window, drifting), and the warm motor's own (at every 50 ms).",
        "",
        "| model | speed error rms | angle error mean | angle error rms |",
        "|---|---|---|---|",
    ]
    for label in ("cold (commissioning's)", "online (10-s window)", "the warm motor's"):
        est = make_estimator(motor, params)
        w, th = [], []
        j = 0
        for k in range(0, len(s.t), step):
            sl = slice(k, k + step)
            if label.startswith("online"):
                while j < len(fits) and fits[j][0] < s.t[k]:
                    est.set_motor(fits[j][3])
                    j += 1
            elif label.startswith("the warm"):
                est.set_motor(motor_at(motor, scenario, float(s.t[k])))
            b = est.update(s.t[sl], s.i_ab[sl], s.v_ab[sl])
            w.append(b.omega_hat)
            th.append(b.angle)
        w, th = np.concatenate(w), np.concatenate(th)
        late = (s.t >= 10.0) & (np.abs(np.gradient(s.omega, s.t)) < 1.0)
        e_w = (w - s.omega)[late]
        e_th = np.degrees(np.angle(np.exp(1j * (th - motor.n_p * s.theta))))[late]
        lines.append(
            f"| {label} | {100 * np.sqrt(np.mean(e_w**2)) / np.mean(np.abs(s.omega[late])):.3f} % "
            f"| {np.mean(e_th):+.2f} deg | {np.sqrt(np.mean(e_th**2)):.2f} deg |"
        )
    return lines


def table(s, motor, scenario) -> tuple[list[str], list[tuple]]:
    lines = [
        f"### Online identification through a {RISE:g}-K ramp over {DURATION:g} s (IPM, seed 0)",
        "",
        "Each fit's value / the motor's at the fit's time - 1, over the fits after the first",
        "full window: worst and mean of |.|, and how many within 0.5 % (lambda_m) or 5 % (R)",
        "of the fits that determined it.",
        "",
        "| fit | lambda_m worst / mean | within 0.5 % | R worst / mean | within 5 % |",
        "|---|---|---|---|---|",
    ]
    runs = {}
    for window_s, drift in ((10.0, False), (10.0, True), (5.0, True)):
        rows = [r for r in follow(s, motor, scenario, window_s, drift) if r[0] >= window_s]
        runs[window_s, drift] = rows
        cells = []
        for col, name, bound in ((1, "lambda_m", 0.005), (2, "R", 0.05)):
            err = np.array(
                [r[col] / getattr(motor_at(motor, scenario, r[0]), name) - 1.0 for r in rows]
            )
            e = np.abs(err[np.isfinite(err)])
            if not len(e):
                cells += ["--", "--"]
                continue
            cells.append(f"{100 * e.max():.2f} % / {100 * e.mean():.2f} %")
            cells.append(f"{int((e < bound).sum())}/{len(e)}")
        label = f"{window_s:g}-s window, " + ("drifting" if drift else "constant") + " lambda_m, R"
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
        print(f"  {label} done", file=sys.stderr, flush=True)
    return lines, runs[10.0, True]


def ten_seconds(seeds: int = 5) -> list[str]:
    """Online identification's first 10 s of ordinary operation (issue 37's online
    target): the IPM, 5 reference and 3 load steps at random times, the fit that ends
    at 10 s; identified / true - 1 per seed ("--": not determined)."""
    keys = (("lambda_m", "lambda_m"), ("R", "R"), ("L_q", "Lq"), ("L_d", "Ld"))
    lines = [
        f"### Online identification after 10 s of ordinary operation (IPM, {seeds} seeds)",
        "",
        "The fit of the samples 0-10 s, as the node makes it (drifting lambda_m and R);",
        "identified / true - 1 (issue 37's bounds: lambda_m 1 %, R 10 %, L_q 5 %, L_d 10 %).",
        "",
        "| seed | lambda_m | R | L_q | L_d |",
        "|---|---|---|---|---|",
    ]
    for seed in range(seeds):
        motor, drive, _, rate = unknown_drive_case(CONFIG / "foc_idle_load_step_ipm.yaml", seed)
        scenario = random_steps(seed + 50, duration=10.0, speed_steps=5, load_steps=3)
        s = simulate(scenario, motor, drive, rate, seed=seed)
        oi = OnlineIdentifier(motor, OnlineOptions(window_s=10.0, period_s=100.0, min_span_s=9.9))
        oi.add(s.t, s.i_ab, s.v_ab)
        oi.poll()
        r = oi.result
        if r is None:
            lines.append(f"| {seed} | {oi.failure} | | | |")
            continue
        cells = [
            f"{100 * (r.values[k] / getattr(motor, a) - 1):+.2f} %" if k in r.std_errors else "--"
            for k, a in keys
        ]
        lines.append(f"| {seed} | " + " | ".join(cells) + " |")
        print(f"  10 s, seed {seed} done", file=sys.stderr, flush=True)
    return lines


def main() -> list[str]:
    s, motor, drive, scenario = record()
    lines, fits = table(s, motor, scenario)
    return lines + flux_pll_runs(s, motor, drive, scenario, fits) + [""] + ten_seconds()


if __name__ == "__main__":
    from sensorless_speed.docblocks import publish

    sys.exit(
        publish(
            main(),
            Path(__file__).resolve().parents[2] / "docs" / "identification.md",
            "python test/bench/bench_drift.py",
        )
    )
