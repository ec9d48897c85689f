"""motor_identify's core: accuracy on the FOC cases (no encoder, only n_p) and its time.

    python test/bench/bench_identify.py      (also part of make bench)

Accuracy: identified / true - 1 per parameter ("--" = refused: not determined to 20 %),
on the shipped FOC params files (config/), seed 0, and with current-sensor offsets; and
on the IPM under drives the method was not developed on (other loop bandwidths and
inertia, reference and load steps at random times, 5 seeds each).
Time: the 3.5-s, 4-kHz IPM recording (14001 samples), best of 3, side by side with
one run of the parameter-free frequency estimator over the same record (the first
step of the identification), as a ratio.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from sensorless_speed.config import load_params_file
from sensorless_speed.estimators import estimate
from sensorless_speed.identify import IdentificationError, identify_recording
from sensorless_speed.params import DriveParams, EstimatorParams, MotorParams
from sensorless_speed.scenarios import scenario_from_mapping
from sensorless_speed.simulate import simulate

CONFIG = Path(__file__).resolve().parents[2] / "config"
CASES = [
    ("IPM 2.2 kW, MTPA, PWM, dead time", "foc_idle_load_step_ipm", {}),
    (
        "IPM, sensor offsets 0.2/-0.12 A, gain 1.02",
        "foc_idle_load_step_ipm",
        {"current_offset_a": 0.2, "current_offset_b": -0.12, "current_gain_b": 1.02},
    ),
    ("IPM, speed ramps", "foc_ramps_ipm", {}),
    ("Table 1, ZOH", "foc_idle_load_step", {}),
    ("Table 1, PWM, dead time", "foc_idle_load_step", {"converter": "pwm", "dead_time": 2e-6}),
    ("robot joint 30 uH, 20 kHz", "foc_robot_joint", {}),
    # L_q here against the unsaturated 51 mH; the incremental inductance at the load
    # (i_q 4.06 A) is 35.2 mH, the apparent 41.6 mH (test_identify)
    ("IPM, q axis saturating to 70 % at 9 A", "foc_saturated_ipm", {}),
]
KEYS = (("lambda_m", "lambda_m"), ("R", "R"), ("L_q", "Lq"), ("L_d", "Ld"))


def _record(cfg: str, overrides: dict):
    sim = load_params_file(CONFIG / f"{cfg}.yaml", "motor_sim")
    motor = MotorParams.from_mapping(sim["motor"])
    drive = DriveParams.from_mapping({**sim["drive"], **overrides})
    s = simulate(scenario_from_mapping(sim["scenario"]), motor, drive, sim["sample_rate"])
    return s, motor


def accuracy() -> list[str]:
    lines = [
        "### motor_identify: identified / true - 1, no encoder (only n_p), seed 0",
        "",
        "| recording | lambda_m | R | L_q (L) | L_d | time [s] |",
        "|---|---|---|---|---|---|",
    ]
    for label, cfg, overrides in CASES:
        s, motor = _record(cfg, overrides)
        t0 = time.perf_counter()
        try:
            r = identify_recording(s.t, s.i_ab, s.v_ab, motor.n_p)
        except IdentificationError as exc:
            lines.append(f"| {label} | {exc} | | | | |")
            continue
        dt = time.perf_counter() - t0
        cells = []
        for key, attr in KEYS:
            if key == "L_d" and not motor.salient:
                cells.append("(non-salient)")
            elif key in r.std_errors:
                err = r.values[key] / getattr(motor, attr) - 1.0
                cells.append(
                    f"{100 * err:+.1f} % (se {100 * r.std_errors[key] / r.values[key]:.1f} %)"
                )
            else:
                cells.append("--")
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {dt:.2f} |")
    return lines


#: issue 37's offline targets (|identified / true - 1|)
TARGETS = {"lambda_m": 0.01, "R": 0.10, "L_q": 0.05, "L_d": 0.10}


def unknown_drives(seeds: int = 5) -> list[str]:
    """The IPM under drives the method was not developed on (cases.UNKNOWN_DRIVES),
    reference and load steps at random times, ``seeds`` seeds each."""
    from sensorless_speed.cases import UNKNOWN_DRIVES, unknown_drive_case

    lines = [
        f"### motor_identify on drives it was not developed on: the IPM, {seeds} seeds each",
        "",
        "Reference and load steps at random times (scenarios.random_steps); worst",
        "|identified / true - 1| over the seeds, and how many refused; in brackets how many",
        "of the seeds meet issue 37's targets (lambda_m 1 %, R 10 %, L_q 5 %, L_d 10 %).",
        "",
        "| current loop, speed loop, inertia | lambda_m | R | L_q | L_d |",
        "|---|---|---|---|---|",
    ]
    for scales in UNKNOWN_DRIVES:
        worst = dict.fromkeys(TARGETS, 0.0)
        refused = dict.fromkeys(TARGETS, 0)
        met = dict.fromkeys(TARGETS, 0)
        for seed in range(seeds):
            motor, drive, scenario, rate = unknown_drive_case(
                CONFIG / "foc_idle_load_step_ipm.yaml", seed, *scales
            )
            s = simulate(scenario, motor, drive, rate, seed=seed)
            try:
                r = identify_recording(s.t, s.i_ab, s.v_ab, motor.n_p)
            except IdentificationError:
                for key in TARGETS:
                    refused[key] += 1
                continue
            for key, attr in KEYS:
                if key not in r.std_errors:
                    refused[key] += 1
                    continue
                err = abs(r.values[key] / getattr(motor, attr) - 1.0)
                worst[key] = max(worst[key], err)
                met[key] += err < TARGETS[key]
            print(f"  {scales} seed {seed} done", file=sys.stderr, flush=True)
        cells = [
            f"{100 * worst[k]:.2f} % ({met[k]}/{seeds}"
            + (f", {refused[k]} refused)" if refused[k] else ")")
            for k in TARGETS
        ]
        label = ", ".join(f"x{x:g}" for x in scales)
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def timing() -> list[str]:
    s, motor = _record("foc_idle_load_step_ipm", {})
    best_id = best_est = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        estimate(
            s.t, s.i_ab, s.v_ab, MotorParams(n_p=motor.n_p), EstimatorParams(method="frequency")
        )
        best_est = min(best_est, time.perf_counter() - t0)
        t0 = time.perf_counter()
        identify_recording(s.t, s.i_ab, s.v_ab, motor.n_p)
        best_id = min(best_id, time.perf_counter() - t0)
    return [
        "### motor_identify: time for the 3.5-s, 4-kHz IPM recording (14001 samples), best of 3",
        "",
        "| step | time [s] | ratio |",
        "|---|---|---|",
        f"| frequency estimate over the record | {best_est:.3f} | 1 |",
        f"| identification (estimate, fits, jackknife) | {best_id:.3f} "
        f"| {best_id / best_est:.1f} |",
    ]


def main() -> list[str]:
    return accuracy() + [""] + unknown_drives() + [""] + timing()


if __name__ == "__main__":
    from sensorless_speed.docblocks import publish

    sys.exit(
        publish(
            main(),
            Path(__file__).resolve().parents[2] / "docs" / "identification.md",
            "python test/bench/bench_identify.py",
        )
    )
