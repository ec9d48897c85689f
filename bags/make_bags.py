"""Regenerate the shipped bags with the suite itself (live motor_sim -> bag_recorder).

    make bags            (or: source env.sh && python bags/make_bags.py [NAME ...])
    python bags/make_bags.py --results-only      (re-validate the bags as they are)

Each bag: the scenario's params file from config/, 500 Hz (the FOC bag: 4 kHz,
the drive's control rate), batches of 100 samples on motor/samples_ab, truth
(motor/joint_state) every 10th sample, mcap with zstd chunk compression. The script checks that every sample and
every truth message arrived, then runs speed_validate (all methods) on each
bag and writes bags/results.json and bags/results.md (the README table).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
BATCH = 100
TRUTH_EVERY = 10
#: name -> (duration [s], sample rate [Hz])
BAGS = {
    "paper_step": (260.0, 500.0),
    "paper_sine": (150.0, 500.0),
    "paper_noise": (100.0, 500.0),
    "constant_matched": (60.0, 500.0),
    "foc_idle_load_step_ipm": (3.5, 4000.0),
}


def record(name: str, duration: float, domain: int, rate: float) -> Path:
    bag = HERE / name
    if bag.exists():
        shutil.rmtree(bag)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    params = ROOT / "config" / f"{name}.yaml"
    py = sys.executable
    rec = subprocess.Popen(
        [py, "-m", "sensorless_speed_ros.nodes.bag_recorder", "--ros-args",
         "-p", f"output:={bag}", "-p", "compress:=true",
         "-p", "topics:=[motor/samples_ab, motor/joint_state]"],
        env=env, start_new_session=True)
    try:
        sim = subprocess.run(
            [py, "-m", "sensorless_speed_ros.nodes.motor_sim", "--ros-args",
             "--params-file", str(params), "-p", f"sample_rate:={rate}",
             "-p", f"batch_size:={BATCH}", "-p", f"truth_every:={TRUTH_EVERY}",
             "-p", f"real_time_factor:={20.0 if rate <= 500 else 1.0}", "-p", "wait_for_subscribers:=1",
             "-p", f"scenario.duration:={duration}"],
            env=env, check=False)
        if sim.returncode != 0:
            raise SystemExit(f"motor_sim failed for {name}")
        time.sleep(1.0)
    finally:
        rec.send_signal(2)
        rec.wait(30)
    from sensorless_speed_ros.bag import read_samples

    s = read_samples(bag)
    n = int(round(duration * rate)) + 1
    if s.ns.shape[0] != n or s.truth_ns.shape[0] != -(-n // TRUTH_EVERY):
        raise SystemExit(f"{name}: {s.ns.shape[0]}/{n} samples, {s.truth_ns.shape[0]} truth: "
                         "recording lost messages, run again")
    return bag


def main(names: list[str], results_only: bool = False) -> int:
    from sensorless_speed.metrics import format_table
    from sensorless_speed_ros.cli.bag_validation import load_settings, validate
    from sensorless_speed_ros.bag import read_samples
    from sensorless_speed.estimators import ESTIMATORS

    results_path = HERE / "results.json"
    results = json.loads(results_path.read_text()) if results_path.exists() else {}
    for k, name in enumerate(names):
        print(f"== {name}", flush=True)
        duration, rate = BAGS[name]
        bag = HERE / name if results_only else record(name, duration, 60 + k, rate)
        motor, params, changes = load_settings(ROOT / "config" / f"{name}.yaml")
        rows, *_ = validate(read_samples(bag), motor, params, list(ESTIMATORS), changes)
        results[name] = [{k2: r[k2] for k2 in ("method", "samples", "omega_true_final",
                                                "omega_hat_final", "final_error", "rms_error",
                                                "settling_time_s")} for r in rows]
    results_path.write_text(json.dumps(results, indent=2) + "\n")
    table_rows = [{"bag": f"bags/{n}", **r} for n in BAGS if n in results for r in results[n]]
    table = format_table(table_rows, first="bag,method")
    (HERE / "results.md").write_text(table + "\n")
    print(table)
    from sensorless_speed.docblocks import write_block

    if write_block(ROOT / "docs" / "validation.md", "make bags", table):
        print("docs/validation.md updated", file=sys.stderr)
    return 0


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--results-only"]
    sys.exit(main(args or list(BAGS), "--results-only" in sys.argv))
