"""The encoder guard over every FOC scenario of the suite at ten seeds: false alarms
(healthy encoder) and the detection of a stuck encoder halfway through.

    python test/bench/bench_guard.py     (also in make bench; writes its docs block)

flux_pll's virtual encoder (the true model, default settings), published once a batch
of 20 samples, against the simulated encoder (4096 counts, 1 kHz); the guard's defaults.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE.parent / "unit"))

SCENARIOS = ["foc_idle_load_step_ipm", "foc_ramps_ipm", "foc_robot_joint", "foc_idle_load_step"]
SEEDS = range(10)


def main() -> list[str]:
    from test_guard_scenarios import _guarded

    lines = [
        "### encoder_guard: false alarms and stuck-encoder detection, 10 seeds a scenario",
        "",
        "| scenario | healthy runs with a false alarm | stuck at half time: detected "
        "| detection delay [ms] (worst) |",
        "|---|---|---|---|",
    ]
    for config in SCENARIOS:
        false_alarms, found, worst = 0, 0, 0.0
        for seed in SEEDS:
            _, first, s = _guarded(config, seed)
            false_alarms += first is not None
            half = 0.5 * float(s.t[-1])
            _, first, _ = _guarded(config, seed, fault="stuck", fault_at=half)
            if first is not None and first[1] == "stuck":
                found += 1
                worst = max(worst, 1e3 * (first[0] - half))
        lines.append(
            f"| {config} | {false_alarms} of {len(SEEDS)} | {found} of {len(SEEDS)} | {worst:.1f} |"
        )
        print(lines[-1], file=sys.stderr, flush=True)
    return lines


if __name__ == "__main__":
    from sensorless_speed.docblocks import publish

    sys.exit(
        publish(
            main(), HERE.parents[1] / "docs" / "validation.md", "python test/bench/bench_guard.py"
        )
    )
