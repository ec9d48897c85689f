"""A recorder that dies (SIGKILL, full disk) loses at most one checkpoint period (issue 11).

Real processes on the test's own DDS domain, stopped by their PID. The
recorder's own diagnostics say how many messages it had received when it was
killed; what survives is read back with the suite's readers and the mcap
library's, and compared with that count and the checkpoint period.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys

import pytest
from helpers import DiagProbe, Proc, RosContext, params, ros_env
from sensorless_speed_ros.cli import bag_reindex, speed_validate

from sensorless_speed_ros import bag as bg
from sensorless_speed_ros import recovery as rc

RATE = 1000.0  # pairs a second (motor_sim's default, real time)
PERIOD = 1.0  # checkpoint_period [s], the recorder's default
PAIRS = ["-p", "topics:=[motor/current_ab, motor/voltage_ab, motor/joint_state]"]


@pytest.fixture
def env(domain):
    """The processes of this file talk over UDP on loopback only (no shared memory):
    a participant killed by SIGKILL leaves Fast DDS's shared-memory port of its
    participant id behind, and a recorder started next that reuses the id can stay
    unmatched with the running simulator (seen once in CI: 0 messages in 120 s after
    three killed recorders; eProsima/Fast-DDS issues 2811, 5053)."""
    return {**ros_env(domain), "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}


def _recorder(procs, bag, storage, name):
    return procs.start(
        "sensorless_speed_ros.nodes.bag_recorder",
        ["-p", f"output:={bag}", "-p", f"storage:={storage}", *PAIRS],
        name=name,
    )


def _kill_when_recorded(ctx, probe, rec, n: int) -> int:
    """SIGKILL the recorder as soon as its diagnostics report >= n pairs; the pairs it had.

    The pairs the recorder had received: the smaller of its current and voltage
    counts (one subscription may run ahead of the other under load).

    The recorder's diagnostics and checkpoint timers start together (1 s and
    half the period), so the kill lands just before a checkpoint completes: the
    worst case, a loss of one checkpoint interval plus the checkpoint's own time.
    """

    def counts() -> tuple[float, float]:
        return tuple(
            probe.value("bag_recorder", f"messages motor/{t}") for t in ("current_ab", "voltage_ab")
        )

    def pairs() -> float:
        return min(counts())

    probe.last.clear()
    if not ctx.spin_until(lambda: pairs() >= n, 120.0):
        c, v = counts()  # -1: no diagnostics from the recorder at all
        pytest.fail(
            f"{n} pairs not recorded in 120 s: current {c:.0f}, voltage {v:.0f} messages, "
            f"recorder alive {rec.alive()}; its output: {rec.output()[-3000:]!r}; "
            f"diagnostics: {probe.last}"
        )
    rec.signal(signal.SIGKILL)
    rec.wait(10)
    return int(pairs())


def _recording(ctx, probe, procs, bag, storage, name):
    """A recorder that has recorded a first pair: (process, its bag).

    A recorder started after SIGKILLed ones stayed unmatched with the running
    simulator once in about ten runs with the suite's tests side by side (0 messages in
    120 s, UDP only: a DDS discovery fault, not the recorder's); the recorder is then
    stopped by its PID and started once more, on a bag of its own, and the run says so.
    """
    for attempt in range(2):
        rec = _recorder(procs, bag, storage, f"{name}-{attempt}")
        probe.last.clear()
        if ctx.spin_until(
            lambda: probe.value("bag_recorder", "messages motor/current_ab") > 0, 60.0
        ):
            return rec, bag
        rec.stop()
        print(f"{name}: recorder unmatched for 60 s (DDS discovery), started again")
        bag = bag.with_name(f"{bag.name}_again")
    pytest.fail(f"{name}: no recorder matched the simulator in two starts: {rec.output()[-2000:]}")


def _validated_samples(bag, capsys) -> int:
    out = bag.parent / f"{bag.name}.json"
    code = speed_validate.main([str(bag), "--method", "frequency", "--json", str(out)])
    err = capsys.readouterr().err
    assert code == 0, err
    assert sum(ln.startswith("warning:") for ln in err.splitlines()) == 1, err
    return json.loads(out.read_text())[0]["samples"]


def test_sigkill_mid_recording_loses_at_most_one_checkpoint_period(procs, domain, tmp_path, capsys):
    ctx = RosContext(domain)
    try:
        probe = DiagProbe(ctx)
        sim = procs.start(
            "sensorless_speed_ros.nodes.motor_sim",
            params({"scenario.name": "paper_step", "scenario.duration": "0.0"}),
        )
        # several kill times, none a multiple of the checkpoint period
        cases = [
            ("mcap", 1300),
            ("mcap", 2700),
            ("mcap", 4100),
            ("sqlite3", 1600),
            ("sqlite3", 3400),
        ]
        for k, (storage, n) in enumerate(cases):
            bag = tmp_path / f"{storage}_{n}"
            rec, bag = _recording(ctx, probe, procs, bag, storage, f"rec{k}")
            received = _kill_when_recorded(ctx, probe, rec, n)
            assert received >= n
            samples = _validated_samples(bag, capsys)
            # recorded seconds = received / RATE; a pair needs its voltage too (1 spare).
            # Checkpoints come every half period: a kill loses the half period since
            # the last one, plus what the checkpoint itself and delivery take (0.2 s)
            lost_s = (received - samples) / RATE
            assert lost_s <= PERIOD / 2 + 0.2, (storage, n, received, samples)
            assert samples <= received + RATE * 2  # and nothing made up
            with capsys.disabled():  # the measured loss, for the record (pytest -s)
                print(
                    f"{storage}: killed at {received} pairs, {samples} validated, "
                    f"lost {(received - samples) / RATE:.3f} s"
                )
            # the repaired bag opens in the indexed readers with the same messages
            fixed = tmp_path / f"{storage}_{n}_fixed"
            assert bag_reindex.main([str(bag), "-o", str(fixed)]) == 0, capsys.readouterr()
            capsys.readouterr()
            assert len(bg.read_samples(fixed).ns) == samples
        assert sim.alive()
    finally:
        ctx.close()


def _limit_file_size(limit: int):
    def preexec():
        # A full disk, as the writer sees it: writes beyond `limit` bytes fail
        # (EFBIG; Python ignores SIGXFSZ, so the write call reports it).
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return preexec


def _mount_small_tmpfs(path) -> bool:
    path.mkdir()
    try:
        r = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "size=400k", "tmpfs", str(path)],
            capture_output=True,
            timeout=10,
        )
    except (OSError, subprocess.TimeoutExpired):
        return False
    return r.returncode == 0


@pytest.mark.parametrize("how", ["file_size_limit", "small_tmpfs"])
@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_full_disk_stops_with_one_line_and_keeps_what_was_written(
    how, storage, env, domain, tmp_path, capsys
):
    where = tmp_path / "disk"
    mounted = False
    if how == "small_tmpfs":
        mounted = _mount_small_tmpfs(where)
        if not mounted:
            pytest.skip("cannot mount a tmpfs here (needs root); the file-size limit case runs")
        preexec = None
    else:
        where.mkdir()
        preexec = _limit_file_size(300_000)
    bag = where / "bag"
    rec = sim = None
    try:
        args = [
            sys.executable,
            "-m",
            "sensorless_speed_ros.nodes.bag_recorder",
            "--ros-args",
            "-p",
            f"output:={bag}",
            "-p",
            f"storage:={storage}",
            *PAIRS,
        ]
        log = tmp_path / "rec.log"
        rec = _PreexecProc(args, env, log, preexec)
        sim = Proc.module(
            "sensorless_speed_ros.nodes.motor_sim",
            params({"scenario.duration": "0.0", "wait_for_subscribers": "1"}),
            env,
            tmp_path / "sim.log",
        )
        code = rec.wait(120)
        out = rec.output()
        errors = [ln for ln in out.splitlines() if "ERROR" in ln]
        assert code == 2, out
        assert len(errors) == 1 and "cannot write" in errors[0], out
        assert "Traceback" not in out
        # everything up to the last checkpoint is readable
        declared = _declared(bag)
        s = bg.read_samples(bag)
        # every message the last checkpoint declared is there; pairs may lack the
        # halves that the writer thread had not written yet (it writes in intake order)
        found = rc.recover(bag)
        ids = {t.id for t in found.topics if t.topic.endswith(("current_ab", "voltage_ab"))}
        kept = sum(1 for m in found.messages if m[0] in ids)
        assert declared > 0 and kept >= declared, (declared, kept)
        assert len(s.ns) >= declared // 2 - 1001, (declared, len(s.ns))
        assert s.warning is not None
    finally:
        for p in (sim, rec):
            if p is not None:
                p.stop()
        if mounted:
            subprocess.run(["umount", "-l", str(where)], timeout=10)


def _declared(bag) -> int:
    """Messages on the pair topics the last checkpoint's metadata.yaml declares."""
    import yaml

    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return sum(
        t["message_count"]
        for t in info["topics_with_message_count"]
        if t["topic_metadata"]["name"].endswith(("current_ab", "voltage_ab"))
    )


class _PreexecProc(Proc):
    """Proc with a preexec hook (resource limits) in the child."""

    def __init__(self, args, env, log, preexec):
        self.log_path = log
        self._log = open(log, "w")
        self.proc = subprocess.Popen(
            args,
            env=env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            preexec_fn=preexec,
        )
        self.pid = self.proc.pid


def test_player_plays_every_recovered_message_of_a_killed_bag(procs, domain, tmp_path):
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from sensorless_speed_ros.nodes.common import data_qos

    # a killed recording: the suite's writer abandoned after checkpoints
    bag = tmp_path / "killed"
    code = subprocess.run(
        [
            sys.executable,
            "-c",
            "import os, sys\n"
            "from rclpy.serialization import serialize_message\n"
            "from sensorless_speed_ros import bag as bg, convert as cv\n"
            "w = bg.open_writer(__import__('pathlib').Path(sys.argv[1]))\n"
            "c = bg.add_topic(w, 'motor/current_ab', 'geometry_msgs/msg/Vector3Stamped')\n"
            "for k in range(900):\n"
            "    w.write(c, k * 10**6, serialize_message(cv.vector3_stamped(k * 10**6, k, 0.0)))\n"
            "    if k == 599: bg.checkpoint(w)\n"
            "os._exit(0)\n",
            str(bag),
        ],
        timeout=60,
    ).returncode
    assert code == 0
    assert len(rc.recover(bag).messages) == 600
    ctx = RosContext(domain)
    got = []
    try:
        node = ctx.add(rclpy.create_node("probe", context=ctx.context))
        node.create_subscription(
            Vector3Stamped, "motor/current_ab", lambda m: got.append(m.vector.x), data_qos(1000)
        )
        player = procs.start(
            "sensorless_speed_ros.nodes.bag_player", params({"bag": bag, "rate": "0.0"})
        )
        assert ctx.spin_until(lambda: len(got) >= 600 or not player.alive(), 60.0)
        assert player.wait(30) == 0, player.output()
        ctx.spin_until(lambda: len(got) >= 600, 5.0)
    finally:
        ctx.close()
    assert got == [float(k) for k in range(600)]
    warn = [ln for ln in player.output().splitlines() if "WARN" in ln and "bag_reindex" in ln]
    assert len(warn) == 1 and "recovered 600 complete messages" in warn[0]


def test_process_killed_before_its_first_message_leaves_a_recognisable_bag(
    procs, domain, tmp_path, capsys
):
    bag = tmp_path / "early"
    # the measurement topics only, with nothing publishing them
    rec = procs.start("sensorless_speed_ros.nodes.bag_recorder", ["-p", f"output:={bag}", *PAIRS])
    ctx = RosContext(domain)
    try:
        probe = DiagProbe(ctx)  # the first diagnostics come after the first checkpoint
        assert ctx.spin_until(lambda: probe.value("bag_recorder", "messages") >= 0, 30.0)
    finally:
        ctx.close()
    rec.signal(signal.SIGKILL)
    rec.wait(10)
    assert (bag / "metadata.yaml").is_file()
    assert {t.topic for t in rc.recover(bag).topics} >= {"/motor/current_ab", "/motor/voltage_ab"}
    # no samples: exit 2 with one line that says what was recovered
    assert speed_validate.main([str(bag)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "0 complete messages recovered" in err[0], err
    assert os.path.isdir(bag)


def test_sigkill_during_a_fast_run_keeps_all_but_the_last_second(procs, domain, tmp_path, capsys):
    """The issue's case: recorder first, then motor_sim at real_time_factor 5 (5 kHz
    pairs asked for; motor_sim makes what it can); SIGKILL of the recorder as soon as
    the simulator's diagnostics report 40000 published pairs: the bag holds at least
    the pairs published by then but one second's worth (at 5 kHz: 5000)."""
    import time

    bag = tmp_path / "fast"
    rec = procs.start(
        "sensorless_speed_ros.nodes.bag_recorder",
        ["-p", f"output:={bag}", *PAIRS],
        name="rec_fast",
    )
    deadline = time.monotonic() + 30
    while "recording" not in rec.output() and time.monotonic() < deadline:
        time.sleep(0.05)
    ctx = RosContext(domain)
    try:
        probe = DiagProbe(ctx)
        procs.start(
            "sensorless_speed_ros.nodes.motor_sim",
            params(
                {
                    "scenario.name": "paper_step",
                    "scenario.duration": "0.0",
                    "real_time_factor": "5.0",
                }
            ),
            name="sim_fast",
        )
        assert ctx.spin_until(
            lambda: probe.value("motor_sim", "samples_published") >= 40_000, 120.0
        ), (rec.output(), probe.last)
        rec.signal(signal.SIGKILL)
        published = int(probe.value("motor_sim", "samples_published"))
        rec.wait(10)
    finally:
        ctx.close()
    samples = _validated_samples(bag, capsys)
    with capsys.disabled():
        print(f"rtf 5: {published} published by the kill, {samples} in the bag")
    assert samples >= published - 5 * RATE, (published, samples)
