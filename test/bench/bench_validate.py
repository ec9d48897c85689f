"""speed_validate on a 260 s, 1 kHz paper_step bag: reading vs estimating.

Writes the bag twice (per-sample pairs, and batches of 100) from the core
simulator with the suite's own message conversion and bag writer, then times
read_samples and the estimation of both methods (best of 3).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader
from sensorless_speed.params import DriveParams, EstimatorParams, MotorParams
from sensorless_speed.scenarios import paper_step
from sensorless_speed.simulate import simulate
from sensorless_speed_ros.cli.speed_validate import validate

from sensorless_speed_ros import bag as bg
from sensorless_speed_ros import convert as cv


def write_bag(path: Path, s, batch: int) -> None:
    w = bg.open_writer(path)
    truth = bg.add_topic(w, cv.TOPIC_TRUTH, bg.SUITE_TOPICS[cv.TOPIC_TRUTH])
    ns = [cv.sec_to_ns(t) for t in s.t.tolist()]
    if batch == 1:
        ci = bg.add_topic(w, cv.TOPIC_CURRENT, bg.SUITE_TOPICS[cv.TOPIC_CURRENT])
        cvv = bg.add_topic(w, cv.TOPIC_VOLTAGE, bg.SUITE_TOPICS[cv.TOPIC_VOLTAGE])
        il, vl = s.i_ab.tolist(), s.v_ab.tolist()
        for k, stamp in enumerate(ns):
            w.write(ci, stamp, serialize_message(cv.vector3_stamped(stamp, *il[k])))
            w.write(cvv, stamp, serialize_message(cv.vector3_stamped(stamp, *vl[k])))
    else:
        cb = bg.add_topic(w, cv.TOPIC_SAMPLES, bg.SUITE_TOPICS[cv.TOPIC_SAMPLES])
        for a in range(0, len(ns), batch):
            sl = slice(a, a + batch)
            w.write(cb, ns[a], serialize_message(cv.samples_msg(s.t[sl], s.i_ab[sl], s.v_ab[sl])))
    for k in range(0, len(ns), 10):
        w.write(
            truth,
            ns[k],
            serialize_message(cv.joint_state_msg(ns[k], s.theta[k], s.omega[k], s.tau_e[k])),
        )
    w.close()


def main() -> list[str]:
    s = simulate(paper_step(), MotorParams(), DriveParams(), sample_rate=1000.0)
    lines = [
        "### speed_validate: 260 s paper_step at 1 kHz (best of 3, one run)",
        "",
        "| bag layout | messages | raw read [s] | read bag [s] | read / raw | "
        "estimate paper + frequency [s] | read share |",
        "|---|---|---|---|---|---|---|",
    ]
    with tempfile.TemporaryDirectory() as d:
        for batch, label in (
            (1, "per-sample pairs"),
            (100, "batches of 100"),
            (1000, "batches of 1000"),
        ):
            path = Path(d) / f"b{batch}"
            write_bag(path, s, batch)
            read_t, est_t, raw_t = [], [], []
            for _ in range(3):
                t0 = time.perf_counter()
                with Reader(path) as rd:  # the messages off the file, no decoding
                    sum(len(raw) for _c, _t, raw in rd.messages())
                raw_t.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                samples = bg.read_samples(path)
                read_t.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                validate(samples, MotorParams(), EstimatorParams(), ["paper", "frequency"])
                est_t.append(time.perf_counter() - t0)
            r, e, w = min(read_t), min(est_t), min(raw_t)
            lines.append(
                f"| {label} | {samples.messages} | {w:.3f} | {r:.3f} | {r / w:.1f}x "
                f"| {e:.2f} | {r / (r + e):.0%} |"
            )
    return lines


if __name__ == "__main__":
    print("\n".join(main()))
