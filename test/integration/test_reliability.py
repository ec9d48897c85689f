"""Faults with real processes (torn down by PID): kills, restarts, bursts, loops."""

from __future__ import annotations

import math
import signal
import time

import numpy as np
from helpers import DiagProbe, RosContext, params, wait_recorded
from rosbags.rosbag2 import Reader
from test_nodes_inprocess import Injector, Probe, _good

from sensorless_speed_ros import bag as bg

SIM_BATCH = params(
    {
        "scenario.name": "paper_step",
        "scenario.duration": "0.0",
        "batch_size": "50",
        "real_time_factor": "2.0",
    }
)


def _rss_kib(pid: int) -> int:
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def test_estimator_killed_and_restarted_recorder_keeps_recording(procs, domain, tmp_path):
    bag = tmp_path / "bag"
    rec = procs.start(
        "sensorless_speed_ros.nodes.bag_recorder",
        ["-p", f"output:={bag}", "-p", "topics:=[motor/samples_ab, estimator/speed]"],
    )
    est = procs.start("sensorless_speed_ros.nodes.speed_estimator", [], name="est1")
    ctx = RosContext(domain)
    try:
        probe = Probe(ctx)
        recorded = DiagProbe(ctx)
        sim = procs.start(
            "sensorless_speed_ros.nodes.motor_sim", [*SIM_BATCH, "-p", "wait_for_subscribers:=2"]
        )
        assert ctx.spin_until(lambda: probe.speed and probe.speed[-1][0] > 2e9, 30.0)
        est.signal(signal.SIGKILL)
        est.wait(5)
        killed_at = probe.speed[-1][0]
        before = recorded.value("bag_recorder", "messages estimator/speed")
        procs.start("sensorless_speed_ros.nodes.speed_estimator", [], name="est2")
        # The new estimator resumes from the next samples and converges again.
        assert ctx.spin_until(
            lambda: (
                probe.speed[-1][0] > killed_at + 3e9 and abs(probe.speed[-1][1] - 23.976) < 0.01
            ),
            40.0,
        )
        # the recorder has written estimates of the new estimator too
        assert wait_recorded(ctx, recorded, {"estimator/speed": before + 40}, 30.0)
    finally:
        ctx.close()
    sim.stop()
    assert rec.stop() == 0
    s = bg.read_samples(bag)
    # No gap in what the recorder wrote, across the estimator's restart.
    steps = np.diff(s.ns)
    assert s.ns.shape[0] > 5000 and steps.min() == steps.max() == 1_000_000
    # and the estimates it recorded come from both estimators: before the kill,
    # and from the restarted one, which converged again on later samples
    with Reader(bag) as r:
        conns = [c for c in r.connections if c.topic.endswith("estimator/speed")]
        speeds = [bg.TYPESTORE.deserialize_cdr(raw, c.msgtype) for c, _, raw in r.messages(conns)]
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in speeds])
    assert (stamps <= killed_at).any() and (stamps > killed_at + 3e9).any()
    assert abs(speeds[-1].twist.twist.angular.z - 23.976) < 0.01


def test_burst_at_ten_times_the_rate_is_processed_or_counted(procs, domain):
    est = procs.start(
        "sensorless_speed_ros.nodes.speed_estimator", ["-p", "diagnostics_period:=0.25"]
    )
    ctx = RosContext(domain)
    try:
        inj = Injector(ctx)
        probe = Probe(ctx)
        assert ctx.spin_until(lambda: inj.i.get_subscription_count() > 0, 20.0)
        # pairs until the first shows in the estimator's diagnostics: both sides
        # matched (a lost warm-up pair shows as missing, which the count includes)
        k = 0

        def arrived():
            return probe.diag and int(probe.diag[-1][2]["samples_in"]) >= 1

        while not arrived() and k < 100:
            inj.pair(k * 1_000_000, *_good(k))
            k += 1
            ctx.spin_until(arrived, 0.3)
        assert arrived()

        def send(n, rate):
            nonlocal k
            t0 = time.monotonic()
            for j in range(n):
                if rate:
                    wait = t0 + j / rate - time.monotonic()
                    if wait > 0:
                        time.sleep(wait)
                inj.pair(k * 1_000_000, *_good(k))
                k += 1

        send(1000, 1000.0)
        rss0 = _rss_kib(est.pid)
        send(10000, 10000.0)  # 1 s at ten times the nominal rate (as fast as we can)
        send(1000, 1000.0)

        def accounted():
            # every sent pair is processed, counted missing, or (a half whose partner
            # was lost in the burst, with no later pair to reveal the gap) pending; a
            # pair that arrives after a later one (its halves reordered under load) is
            # counted twice: as missing when the gap was seen, then as rejected; and a
            # pair whose one half waits (pending) while the other half was lost is
            # missing on one stream and pending on the other (seen under a loaded CI
            # run: 11939 in + 62 missing + 3 pending of 12001)
            if not probe.diag:
                return False
            d = probe.diag[-1][2]
            pending = int(d["samples_pending"])
            total = int(d["samples_in"]) + int(d["samples_missing"]) + pending
            return k <= total <= k + int(d["stamps_bad"]) + int(d["stamps_outlier"]) + pending

        assert ctx.spin_until(accounted, 90.0), (  # a loaded machine catches up slowly
            k,
            {
                key: probe.diag[-1][2][key]
                for key in (
                    "samples_in",
                    "samples_missing",
                    "samples_unpaired",
                    "samples_pending",
                    "stamps_bad",
                    "stamps_outlier",
                )
            },
        )
        rss1 = _rss_kib(est.pid)
    finally:
        ctx.close()
    assert est.alive()
    values = probe.diag[-1][2]
    # bounded pairing buffer: at most its capacity (1000) waiting per stream
    assert int(values["samples_pending"]) <= 2 * 1000
    assert rss1 - rss0 < 20_000, (rss0, rss1)  # KiB
    assert all(math.isfinite(w) for _, w, _ in probe.speed)
    assert est.stop() == 0


def test_bag_loop_resets_once_per_jump(procs, domain, recorded_bag):
    est = procs.start(
        "sensorless_speed_ros.nodes.speed_estimator", ["-p", "diagnostics_period:=0.25"]
    )
    ctx = RosContext(domain)
    try:
        probe = Probe(ctx)
        assert probe.wait_ready(ctx), est.output()  # or the estimates may go unheard
        player = procs.start(
            "sensorless_speed_ros.nodes.bag_player",
            params(
                {
                    "bag": recorded_bag,
                    "rate": "4.0",
                    "loop": "true",
                    "publish_clock": "true",
                    "wait_for_subscribers": "1",
                }
            ),
        )
        assert ctx.spin_until(lambda: "loop 2" in player.output(), 30.0), player.output()
        player.stop()
        loops = player.output().count("end of bag: loop")
        # each loop's first batch confirms the new time base: one reset per loop
        assert ctx.spin_until(
            lambda: probe.diag and int(probe.diag[-1][2]["resets"]) == loops, 10.0
        ), (loops, probe.diag[-1] if probe.diag else None)
    finally:
        ctx.close()
    resets = int(probe.diag[-1][2]["resets"])
    assert loops >= 2 and resets == loops, (loops, resets)
    # and says so: in its log once per reset, and in the diagnostics of that period
    assert est.output().count("]: stamps jumped back") == loops, est.output()
    assert any("reset" in d[1] for d in probe.diag)
    assert est.stop() == 0
