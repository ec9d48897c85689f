"""FOC simulation cost: 10 s at 10 kHz, ZOH and PWM converters, side by side in one run.

Target (issue 9): ZOH under 30 s wall. Both motors with published parameters:
Table 1 (non-salient) and the 2.2-kW interior PMSM (salient, PWM with dead time).
"""

from __future__ import annotations

import time
from dataclasses import replace

from sensorless_speed.motors import IPM_2K2, IPM_2K2_FOC, TABLE_1, TABLE_1_FOC
from sensorless_speed.scenarios import foc_idle_load_step
from sensorless_speed.simulate import simulate

DURATION = 10.0
RATE = 10000.0


def _time(motor, drive, scenario) -> float:
    t0 = time.perf_counter()
    simulate(scenario, motor, drive, sample_rate=RATE)
    return time.perf_counter() - t0


def main() -> list[str]:
    t1 = foc_idle_load_step(duration=DURATION)
    ipm = foc_idle_load_step(
        duration=DURATION, speed_values=(78.5, 78.5, 125.7), load_values=(0.0, 0.0, 7.0)
    )
    rows = []
    for label, motor, drive, sc in (
        ("Table 1", TABLE_1, TABLE_1_FOC, t1),
        ("2.2-kW IPM", IPM_2K2, IPM_2K2_FOC, ipm),
    ):
        zoh = _time(motor, replace(drive, converter="zoh"), sc)
        pwm = _time(motor, replace(drive, converter="pwm", dead_time=2e-6), sc)
        rows.append(f"| {label} | {zoh:.1f} | {pwm:.1f} | {pwm / zoh:.1f}x |")
    n = int(DURATION * RATE) + 1
    return [
        f"### FOC simulation: {DURATION:g} s at {RATE:g} Hz ({n} samples, one run)",
        "",
        "| motor | ZOH wall [s] | PWM wall [s] | PWM / ZOH |",
        "|---|---|---|---|",
        *rows,
        "",
        f"Target: ZOH under 30 s wall for {DURATION:g} s at {RATE:g} Hz.",
    ]


if __name__ == "__main__":
    print("\n".join(main()))
