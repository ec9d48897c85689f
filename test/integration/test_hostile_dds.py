"""Hostile messages over DDS from a separate process: the estimator stays alive, publishes
no non-finite value, counts what the publisher says it sent, and converges as if clean."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest
from helpers import RosContext
from test_nodes_inprocess import Probe

HERE = Path(__file__).resolve().parent


def test_hostile_stream_with_corrupted_stamps(procs, domain, env, tmp_path):
    est = procs.start(
        "sensorless_speed_ros.nodes.speed_estimator",
        ["-p", "estimator.method:=frequency", "-p", "diagnostics_period:=0.25"],
    )
    ctx = RosContext(domain)
    try:
        probe = Probe(ctx)
        pub = procs.run([sys.executable, str(HERE / "hostile_pub.py"), "6.0", "11"], "hostile")
        assert ctx.spin_until(lambda: not pub.alive(), 60.0), pub.output()
        assert pub.wait(1) == 0, pub.output()
        sent = json.loads(pub.output().strip().splitlines()[-1])
        n = sent["pairs"]

        def settled(d):  # every half has paired, or has been counted as unpaired
            halves = int(d["samples_unpaired"]) + int(d["samples_pending"])
            # until the node has discovered the voltage publisher, frequency runs on
            # the current alone; those voltages then come late
            alone, late = int(d["samples_current_only"]), int(d["samples_voltage_late"])
            return 2 * int(d["samples_in"]) - alone + late + halves

        def counted():
            return probe.diag and settled(probe.diag[-1][2]) >= 2 * n

        assert ctx.spin_until(counted, 15.0), (sent, probe.diag[-1][2] if probe.diag else None)
        ctx.spin_for(0.3)
    finally:
        ctx.close()
    assert est.alive()
    v = probe.diag[-1][2]
    # every half arrived; halves whose stamp repeats (the corrupted ones: sec = 0 twice,
    # duplicates) can meet the wrong partner in the pairing buffer and be counted unpaired
    assert settled(v) == 2 * n, " ".join(
        f"{k}={x}" for k, x in v.items() if k.startswith(("samples", "stamps"))
    )
    lost = n - int(v["samples_in"])
    repeated = sent["stamp_jump"] + sent["stamp_duplicate"] + sent["stamp_duplicate_of_rejected"]
    assert lost <= repeated
    assert int(v["samples_in"]) == int(v["samples_used"]) + int(v["samples_rejected"])
    outliers, bad = int(v["stamps_outlier"]), int(v["stamps_bad"])
    assert outliers <= sent["stamp_jump"] and bad <= sent["stamp_duplicate"]
    # each pair lost to a collision removes at most one corrupted stamp from the counts
    assert sent["stamp_jump"] + sent["stamp_duplicate"] - (outliers + bad) <= lost
    assert int(v["batches_malformed"]) == sent["malformed"]
    assert int(v["resets"]) == 0
    assert int(v["samples_nonfinite"]) <= sent["bad_float"]
    assert all(math.isfinite(w) and math.isfinite(var) for _, w, var in probe.speed)
    # the clean stream's speed: 20 rad/s (60 rad/s electrical at n_p = 3)
    assert probe.speed[-1][1] == pytest.approx(20.0, rel=5e-3)
    assert est.stop() == 0
