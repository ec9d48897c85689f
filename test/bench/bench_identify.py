"""motor_identify's core: accuracy on the FOC cases (no encoder, only n_p) and its time.

    python test/bench/bench_identify.py      (also part of make bench)

Accuracy: identified / true - 1 per parameter ("--" = refused: not determined to 20 %),
on the shipped FOC params files (config/), seed 0, and with current-sensor offsets.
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
    return accuracy() + [""] + timing()


if __name__ == "__main__":
    from sensorless_speed.docblocks import write_block

    text = "\n".join(main())
    print(text)
    doc = Path(__file__).resolve().parents[2] / "docs" / "identification.md"
    if write_block(doc, "python test/bench/bench_identify.py", text):
        print(f"{doc} updated", file=sys.stderr)
    sys.exit(0)
