"""Held-out accuracy cases of the README that ``make compare`` does not run.

    python test/bench/bench_held_out.py      (also part of make bench)

1. The Table 1 motor with current-sensor offsets over idle speeds: +0.12 / -0.1 A on
   phases a / b, phase b's gain 2 % high, PWM with 2 us dead time, seed 4 (none of the
   defaults was tuned on these), 0.5-1.0 s at idle and from 1.5 s under 1 N m. Error
   of ``frequency`` against the rotor's mean over one electrical period
   (:func:`sensorless_speed.metrics.period_mean`: the offsets swing a light rotor at
   the electrical frequency) and against the instantaneous truth, with the canceller
   of the rates' ripple (the default) and without it (the float path with
   ``tracking.RIPPLE_WIDTH = 0``).
2. Where the error at 13 rad/s (39 rad/s electrical, below the canceller's band) comes
   from: the same record with the voltage channel alone (the current replaced by
   1e-6-A noise), and simulated without dead time.
3. ``config/foc_reversal.yaml`` (the Table 1 motor reversing from 20 to -20 rad/s over
   1 s under 0.2 N m), errors of a 2-rad/s floor in windows around the ramp, with and
   without the canceller.

Accuracy only: no timing, so the numbers are the same on any machine.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
from sensorless_speed.cases import foc_case
from sensorless_speed.estimators import make_estimator
from sensorless_speed.metrics import window_errors
from sensorless_speed.motors import TABLE_1, TABLE_1_FOC
from sensorless_speed.params import EstimatorParams
from sensorless_speed.scenarios import foc_ramp_load
from sensorless_speed.simulate import simulate

from sensorless_speed import tracking

CONFIG = Path(__file__).resolve().parents[2] / "config"
SPEEDS = (13.0, 15.0, 17.0, 20.0, 27.0, 33.0, 40.0, 50.0, 60.0, 70.0, 90.0)
SWEEP_WINDOWS = (("idle", 0.5, 1.0), ("loaded", 1.5, None))
REVERSAL_WINDOWS = (
    ("during the ramp", 1.0, 2.0),
    ("first 0.1 s after it", 2.0, 2.1),
    ("from 0.2 s after it", 2.2, None),
    ("from 0.5 s after it", 2.5, None),
)


def _omega_hat(motor, t, i_ab, v_ab, canceller: bool) -> np.ndarray:
    est = make_estimator(motor, EstimatorParams(method="frequency"))
    if canceller:
        return est.update(t, i_ab, v_ab).omega_hat
    width = tracking.RIPPLE_WIDTH
    est.kernel = False  # the compiled kernel has the module's constants frozen in
    for holder in tracking.holders("RIPPLE_WIDTH"):
        holder.RIPPLE_WIDTH = 0.0
    try:
        return est.update(t, i_ab, v_ab).omega_hat
    finally:
        for holder in tracking.holders("RIPPLE_WIDTH"):
            holder.RIPPLE_WIDTH = width


def _sweep_case(speed: float, dead_time: float = 2e-6):
    plant = replace(TABLE_1, tau_l=0.0)
    drive = replace(
        TABLE_1_FOC,
        converter="pwm",
        dead_time=dead_time,
        current_offset_a=0.12,
        current_offset_b=-0.1,
        current_gain_b=1.02,
    )
    sc = foc_ramp_load(
        duration=2.0,
        speed_times=(0.0,),
        speed_values=(speed,),
        load_times=(0.0, 1.0, 1.0),
        load_values=(0.0, 0.0, 1.0),
    )
    return plant, simulate(sc, plant, drive, 4000.0, seed=4)


def _scores(plant, s, w) -> list[str]:
    """'period mean % (instantaneous %)' per window of the sweep."""
    inst = window_errors(s.t, w, s.omega, SWEEP_WINDOWS, 0.0)
    mean = window_errors(s.t, w, s.omega, SWEEP_WINDOWS, 0.0, plant.n_p)
    return [f"{100 * mean[k]:.2f} % ({100 * inst[k]:.2f} %)" for k, _, _ in SWEEP_WINDOWS]


def speed_sweep(speeds=SPEEDS) -> list[str]:
    lines = [
        "### Table 1 motor with sensor offsets over idle speeds (frequency, seed 4)",
        "",
        "+0.12/-0.1 A, gain 1.02, PWM, 2 us dead time; idle 0.5-1 s, 1 N m from 1.5 s.",
        "Largest error against the rotor's period mean (against the instantaneous truth).",
        "",
        "| speed [rad/s] (electrical) | idle | loaded | idle, no canceller "
        "| loaded, no canceller |",
        "|---|---|---|---|---|",
    ]
    for speed in speeds:
        print(f"  sweep: {speed:g} rad/s", file=sys.stderr, flush=True)
        plant, s = _sweep_case(speed)
        cells = []
        for canceller in (True, False):
            cells += _scores(plant, s, _omega_hat(plant, s.t, s.i_ab, s.v_ab, canceller))
        lines.append(f"| {speed:g} ({plant.n_p * speed:g}) | " + " | ".join(cells) + " |")
    return lines


def low_speed_sources(speed: float = 13.0) -> list[str]:
    plant, s = _sweep_case(speed)
    _, s0 = _sweep_case(speed, dead_time=0.0)
    quiet = 1e-6 * np.random.default_rng(1).standard_normal(s.i_ab.shape)
    rows = (
        ("both channels (the default)", s, s.i_ab, s.v_ab),
        ("voltage channel alone", s, quiet, s.v_ab),
        ("both channels, no dead time", s0, s0.i_ab, s0.v_ab),
    )
    lines = [
        f"### Where the error at {speed:g} rad/s comes from (frequency, seed 4)",
        "",
        "| record | idle | loaded |",
        "|---|---|---|",
    ]
    for label, rec, i_ab, v_ab in rows:
        w = _omega_hat(plant, rec.t, i_ab, v_ab, True)
        lines.append(f"| {label} | " + " | ".join(_scores(plant, rec, w)) + " |")
    for label, rec in (("dead time", s), ("no dead time", s0)):
        swing = window_errors(rec.t, rec.omega, rec.omega, SWEEP_WINDOWS, 0.0, plant.n_p)
        cells = [f"{100 * swing[k]:.2f} %" for k, _, _ in SWEEP_WINDOWS]
        lines.append(f"| the rotor's own swing ({label}) | " + " | ".join(cells) + " |")
    return lines


def reversal() -> list[str]:
    sc, drive, motor, plant, fs, seed = foc_case(CONFIG / "foc_reversal.yaml", {})
    s = simulate(sc, plant, drive, fs, seed=seed)
    lines = [
        "### foc_reversal: 20 -> -20 rad/s over 1-2 s (frequency, errors of a 2-rad/s floor)",
        "",
        "| window | with the canceller | without |",
        "|---|---|---|",
    ]
    errs = [
        window_errors(
            s.t, _omega_hat(motor, s.t, s.i_ab, s.v_ab, c), s.omega, REVERSAL_WINDOWS, 2.0
        )
        for c in (True, False)
    ]
    for label, _, _ in REVERSAL_WINDOWS:
        lines.append(f"| {label} | {100 * errs[0][label]:.2f} % | {100 * errs[1][label]:.2f} % |")
    return lines


def main() -> list[str]:
    return speed_sweep() + [""] + low_speed_sources() + [""] + reversal()


if __name__ == "__main__":
    print("\n".join(main()))
    sys.exit(0)
