"""bag_recorder against a bare rclpy subscriber that only counts (same run, same publisher).

For each pair rate (current + voltage Vector3Stamped, one publisher process,
test/bench/ros_pub.py, SECONDS each), in turn:

- the yardstick: ros_raw_sub.py, one plain rclpy subscriber (SingleThreadedExecutor)
  that counts the complete pairs it received;
- bag_recorder (defaults: KEEP_ALL inputs, writer thread, checkpoints twice a
  second), the pairs in the bag it wrote and the loss its closing line reports.

"zero loss" = every sent pair is in the bag. The recorder must keep at least
what the bare subscriber receives; its closing line must account for every
pair it did not keep (bag + lost = sent).

    python test/bench/bench_recorder.py
"""

from __future__ import annotations

import re
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from bench_ros import SECONDS, _finish, _sent, _start, _stop, raw_pairs  # noqa: E402

RATES = [2000, 5000, 10000, 12000, 15000]


def recorder_pairs(rate: int) -> tuple[int, int, int]:
    """(sent, pairs in the bag, messages the recorder said it lost)."""
    from sensorless_speed_ros import bag as bg

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bag"
        rec = _start(
            [
                "-m",
                "sensorless_speed_ros.nodes.bag_recorder",
                "--ros-args",
                "-p",
                f"output:={out}",
                "-p",
                "topics:=[motor/current_ab, motor/voltage_ab]",
            ]
        )
        time.sleep(1.0)
        pub = _start([str(HERE / "ros_pub.py"), "pairs", str(rate), str(SECONDS)])
        sent = _sent(_finish(pub, 120))
        time.sleep(1.0)
        log = _stop(rec)
        m = re.search(r"bag closed: (\d+) messages in .*, (\d+) lost", log)
        lost = int(m.group(2)) if m else -1
        pairs = bg.read_samples(out).ns.shape[0]
    return sent, pairs, lost


def main() -> list[str]:
    rows = []
    best = 0
    for r in RATES:
        sent_b, got_b = raw_pairs(r)
        sent_r, kept, lost = recorder_pairs(r)
        print(
            f"  {r}: bare subscriber {got_b}/{sent_b}, recorder {kept}/{sent_r} ({lost} lost)",
            file=sys.stderr,
            flush=True,
        )
        rows.append((r, sent_b, got_b, sent_r, kept, lost))
        if kept == sent_r:
            best = max(best, r)
    out = [
        "## bag_recorder against a bare subscriber (pairs/s, each rate for "
        f"{SECONDS:g} s, one run)",
        "",
        "| rate | bare subscriber received | recorder: pairs in bag | recorder: lost (said) |",
        "|---|---|---|---|",
    ]
    for r, sb, gb, sr, kept, lost in rows:
        out.append(f"| {r} | {gb} of {sb} | {kept} of {sr} | {lost} messages |")
    out += ["", f"Highest zero-loss rate of bag_recorder here: {best} pairs/s."]
    return out


if __name__ == "__main__":
    print("\n".join(main()))
