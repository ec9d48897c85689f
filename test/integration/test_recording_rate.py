"""bag_recorder at a real drive's pair rate: 5 kHz current/voltage pairs (10000 messages/s)
from a separate publisher process (test/bench/ros_pub.py, the benchmark's load
generator), through the real recorder process. Every message is accounted for exactly:
what the bag holds plus what the recorder says it lost is what was sent, and the bag's
pairs are the sent stamps. (Measured with the benchmark: no loss at 5-15 kHz here.)"""

from __future__ import annotations

import re
import sys

import numpy as np
from helpers import ROOT, Proc, wait_for_output

from sensorless_speed_ros import bag as bg

RATE, SECONDS = 5000, 2.0


def test_5_khz_pairs_are_recorded_with_every_message_accounted_for(env, tmp_path):
    out = tmp_path / "bag"
    rec = Proc.module(
        "sensorless_speed_ros.nodes.bag_recorder",
        ["-p", f"output:={out}", "-p", "topics:=[motor/current_ab, motor/voltage_ab]"],
        env,
        tmp_path / "rec.log",
    )
    pub = None
    try:
        assert wait_for_output(rec, "recording 2 topics", 60.0), rec.output()
        # the publisher waits until the recorder's subscriptions match, then sends on a
        # schedule of RATE pairs a second, and waits for their acknowledgements
        pub = Proc(
            [
                sys.executable,
                str(ROOT / "test" / "bench" / "ros_pub.py"),
                "pairs",
                str(RATE),
                str(SECONDS),
            ],
            env,
            tmp_path / "pub.log",
        )
        assert pub.wait(120) == 0, pub.output()
        sent = int(re.search(r"sent (\d+)", pub.output()).group(1))
    finally:
        if pub is not None:
            pub.stop()
        code = rec.stop(timeout=30)
    assert code == 0, rec.output()
    assert sent == int(RATE * SECONDS)
    closing = re.search(r"bag closed: (\d+) messages in .*, (\d+) lost", rec.output())
    assert closing, rec.output()
    in_bag, lost = int(closing.group(1)), int(closing.group(2))
    assert in_bag + lost == 2 * sent, (in_bag, lost, sent)
    s = bg.read_samples(out)
    assert s.messages == in_bag
    # the pairs kept are sent stamps (k / RATE s), each once
    k = s.ns * RATE / 1e9
    assert np.array_equal(k, np.round(k)) and np.unique(s.ns).shape[0] == s.ns.shape[0]
    # a lost message costs at most its own pair
    assert sent - lost <= s.ns.shape[0] <= sent
