"""sensorless_demo: the live pipeline without launch.

    sensorless_demo [--scenario paper_step] [--rtf 10] [--batch-size 100]
                    [--duration S] [--method paper] [--out DIR] [--no-record]

Starts speed_estimator, bag_recorder and motor_sim as separate processes on
loopback DDS with a ROS_DOMAIN_ID of their own, shows progress, stops every
child by its PID at the end or on Ctrl-C, prints the final estimate and error,
and validates the recorded bag offline (speed_validate) so that the live and
the offline estimate can be compared. Exit code 0 only if every child
succeeded.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from pathlib import Path

from sensorless_speed.config import load_params_file
from sensorless_speed.encoder_model import FAULTS

CONFIG_NAMES = ("paper_step", "paper_sine", "paper_noise", "constant_matched")


def find_config(name: str) -> Path:
    """config/<name>.yaml of the workspace (source tree or install share)."""
    here = Path(__file__).resolve()
    candidates = [p / "config" / f"{name}.yaml" for p in here.parents]
    try:
        from ament_index_python.packages import get_package_share_directory

        share = Path(get_package_share_directory("sensorless_speed_ros"))
        candidates.insert(0, share / "config" / f"{name}.yaml")
    except Exception:
        pass
    for c in candidates:
        if c.is_file():
            return c
    raise FileNotFoundError(f"no params file config/{name}.yaml found")


class Child:
    """A node process started and stopped by PID, output into a log file."""

    def __init__(self, name: str, args: list[str], env: dict, log_dir: Path):
        self.name = name
        self.log_path = log_dir / f"{name}.log"
        self._log = open(self.log_path, "w")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", *args],
            env=env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout: float = 10.0) -> int:
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode

    def tail(self, n: int = 8) -> str:
        try:
            return "".join(self.log_path.read_text().splitlines(True)[-n:])
        except OSError:
            return ""


class Monitor:
    """In-process subscriber to estimator/speed, truth and diagnostics."""

    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import TwistWithCovarianceStamped
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState

        from ..convert import TOPIC_DIAGNOSTICS, TOPIC_SPEED, TOPIC_TRUTH, stamp_ns
        from ..nodes.common import data_qos

        rclpy.init(args=[])
        self.rclpy = rclpy
        self.node = rclpy.create_node("sensorless_demo_monitor")
        self.speed: deque = deque(maxlen=200000)
        self.speed_ns: deque = deque(maxlen=10)
        self.truth: deque = deque(maxlen=200000)
        self.diag = ("", "")
        self.seen: set[str] = set()
        self.topic_speed = "/" + TOPIC_SPEED
        self._stamp = stamp_ns
        qos = data_qos(1000)
        self.node.create_subscription(TwistWithCovarianceStamped, TOPIC_SPEED, self._on_speed, qos)
        self.node.create_subscription(JointState, TOPIC_TRUTH, self._on_truth, qos)
        self.node.create_subscription(DiagnosticArray, TOPIC_DIAGNOSTICS, self._on_diag, 50)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def _on_speed(self, msg):
        ns = self._stamp(msg.header.stamp)
        self.speed.append((ns / 1e9, msg.twist.twist.angular.z))
        self.speed_ns.append((ns, msg.twist.twist.angular.z))

    def _on_truth(self, msg):
        if msg.velocity:
            self.truth.append((self._stamp(msg.header.stamp) / 1e9, msg.velocity[0]))

    def ready(self, nodes: list[str], timeout: float = 60.0) -> bool:
        """Wait until every node's diagnostics arrived and estimator/speed is discovered.

        Data from a node proves the two participants found each other; only
        then does the simulator start, so no estimate is published unseen.
        """
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            seen = all(any(n in name for name in self.seen) for n in nodes)
            if seen and self.node.count_publishers(self.topic_speed) >= 1:
                return True
            time.sleep(0.05)
        return False

    def _on_diag(self, msg):
        for st in msg.status:
            self.seen.add(st.name)
            if "speed_estimator" in st.name:
                self.diag = (
                    {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}.get(st.level[0], "?"),
                    st.message,
                )

    def close(self):
        self._stop.set()
        self._thread.join(2.0)
        self.node.destroy_node()
        self.rclpy.shutdown()


def final_mean(series, window: float = 1.0) -> float | None:
    if not series:
        return None
    t_end = series[-1][0]
    vals = [v for t, v in series if t >= t_end - window]
    return sum(vals) / len(vals)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="sensorless_demo", description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="paper_step", choices=CONFIG_NAMES)
    ap.add_argument("--params", type=Path, help="params file (default config/<scenario>.yaml)")
    ap.add_argument("--rtf", type=float, default=10.0, help="real-time factor of motor_sim")
    ap.add_argument("--batch-size", type=int, default=100, help="samples per message (1: pairs)")
    ap.add_argument("--duration", type=float, help="override the scenario's duration [s]")
    ap.add_argument("--method", help="estimator.method override (paper, frequency)")
    ap.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    ap.add_argument("--no-record", action="store_true", help="do not record a bag")
    ap.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: from the pid)")
    ap.add_argument(
        "--encoder-fault",
        choices=[f for f in FAULTS if f != "none"],
        help="give motor_sim an encoder (1 kHz) that fails this way halfway through, and run "
        "encoder_guard with flux_pll's virtual encoder beside it",
    )
    args = ap.parse_args(argv)

    params = args.params or find_config(args.scenario)
    out = args.out
    (out / "logs").mkdir(parents=True, exist_ok=True)
    bag = out / "bag"
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    domain = (
        args.domain_id
        if args.domain_id is not None
        else int(os.environ.get("ROS_DOMAIN_ID", 50 + os.getpid() % 50))
    )
    env["ROS_DOMAIN_ID"] = str(domain)
    os.environ.update({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": str(domain)})

    est_args = [
        "sensorless_speed_ros.nodes.speed_estimator",
        "--ros-args",
        "--params-file",
        str(params),
        "-p",
        "publish_regression:=false",
    ]
    if args.encoder_fault:
        # the guard needs an angle: flux_pll's virtual encoder
        args.method = "flux_pll"
    if args.method:
        est_args += ["-p", f"estimator.method:={args.method}"]
    sim_args = [
        "sensorless_speed_ros.nodes.motor_sim",
        "--ros-args",
        "--params-file",
        str(params),
        "-p",
        f"real_time_factor:={args.rtf}",
        "-p",
        f"batch_size:={args.batch_size}",
    ]
    if args.duration is not None:
        sim_args += ["-p", f"scenario.duration:={args.duration}"]
    guard_args = None
    if args.encoder_fault:
        sim_tree = load_params_file(params, "motor_sim")
        duration = args.duration or float(sim_tree.get("scenario", {}).get("duration", 10.0))
        sim_args += ["-p", "encoder.rate:=1000.0", "-p", f"encoder.fault:={args.encoder_fault}"]
        sim_args += ["-p", f"encoder.fault_at:={0.5 * duration}"]
        n_p = load_params_file(params, "speed_estimator").get("motor", {}).get("n_p", 3)
        # a dropout on the node's clock: 1 s, so a busy machine's stall is not one
        guard_args = ["sensorless_speed_ros.nodes.encoder_guard", "--ros-args", "-p", f"n_p:={n_p}"]
        guard_args += ["-p", "timeout:=1.0"]
    record = not args.no_record and _has_recorder()
    if record and bag.exists():
        import shutil

        shutil.rmtree(bag)

    print(
        f"sensorless_demo: {args.scenario} ({params}), real-time factor {args.rtf:g}, "
        f"batch size {args.batch_size}, ROS_DOMAIN_ID {domain}, logs in {out / 'logs'}",
        flush=True,
    )
    interrupted = threading.Event()
    signal.signal(signal.SIGINT, lambda *a: interrupted.set())
    signal.signal(signal.SIGTERM, lambda *a: interrupted.set())
    monitor = Monitor()
    children: list[Child] = []
    codes: dict[str, int] = {}
    try:
        children.append(Child("speed_estimator", est_args, env, out / "logs"))
        if record:
            children.append(
                Child(
                    "bag_recorder",
                    [
                        "sensorless_speed_ros.nodes.bag_recorder",
                        "--ros-args",
                        "-p",
                        f"output:={bag}",
                    ],
                    env,
                    out / "logs",
                )
            )
        if guard_args is not None:
            children.append(Child("encoder_guard", guard_args, env, out / "logs"))
        # the monitor must see the estimator before any sample flows
        waited = ["speed_estimator"] + (["bag_recorder"] if record else [])
        if not monitor.ready(waited):
            print("sensorless_demo: the nodes did not come up within 60 s", file=sys.stderr)
        # motor_sim starts its clock once the estimator (and recorder) match.
        sim_args += ["-p", f"wait_for_subscribers:={2 if record else 1}"]
        sim = Child("motor_sim", sim_args, env, out / "logs")
        children.append(sim)
        t0 = time.monotonic()
        last = 0.0
        while sim.alive() and not interrupted.is_set():
            time.sleep(0.1)
            if any(not c.alive() for c in children if c is not sim):
                break
            if time.monotonic() - last > 2.0:
                last = time.monotonic()
                _progress(monitor, time.monotonic() - t0)
        if not interrupted.is_set():
            # Let the estimator and the recorder drain what is in flight.
            deadline = time.monotonic() + 5.0
            while (
                time.monotonic() < deadline
                and monitor.truth
                and monitor.speed
                and monitor.speed[-1][0] < monitor.truth[-1][0]
            ):
                time.sleep(0.1)
            time.sleep(0.5)
    finally:
        for c in reversed(children):
            codes[c.name] = c.stop()
        monitor.close()
    _progress(monitor, None)
    if guard_args is not None:
        guard_log = next(c for c in children if c.name == "encoder_guard").log_path
        switches = [
            line.strip()
            for line in guard_log.read_text(errors="replace").splitlines()
            if "encoder fault" in line or "from the encoder again" in line
        ]
        print("\nencoder_guard:")
        for line in switches or ["no switch (the fault was not detected)"]:
            print(f"  {line}")
    w, w_hat = final_mean(monitor.truth), final_mean(monitor.speed)
    print("\nlive result (mean over the last second):")
    print(f"  omega      {_f(w)} rad/s (truth)")
    print(f"  omega_hat  {_f(w_hat)} rad/s (estimator/speed, {len(monitor.speed)} messages)")
    if w is not None and w_hat is not None:
        print(f"  error      {w - w_hat:+.4f} rad/s")
    failed = {n: c for n, c in codes.items() if c not in (0, None)}
    for c in children:
        if c.name in failed:
            print(
                f"{c.name} exited with code {failed[c.name]}; last lines of {c.log_path}:\n"
                f"{c.tail()}",
                file=sys.stderr,
            )
    if interrupted.is_set():
        print("interrupted: every child stopped", file=sys.stderr)
        return 130
    if failed:
        return 1
    if record:
        from . import speed_validate

        print(f"\noffline validation of {bag} (same samples, same estimator code):", flush=True)
        methods = [args.method] if args.method else ["paper", "frequency"]
        vargs = [
            str(bag),
            "--params",
            str(params),
            "--plot",
            str(out / "validate.png"),
            "--json",
            str(out / "validate.json"),
        ]
        for m in methods:
            vargs += ["--method", m]
        code = speed_validate.main(vargs)
        if code == 0 and monitor.speed:
            _compare_live_offline(bag, params, args.method, monitor.speed_ns[-1])
        return code
    return 0


def _compare_live_offline(bag: Path, params: Path, method: str | None, last) -> None:
    """The live estimate at its last stamp against the offline run of the recorded samples."""
    import numpy as np

    from ..bag import read_samples
    from . import speed_validate

    motor, est, _ = speed_validate.load_settings(params)
    samples = read_samples(bag)
    _, estimates, _, _ = speed_validate.validate(samples, motor, est, [method or est.method])
    w_off = next(iter(estimates.values()))
    k = np.flatnonzero(samples.ns == last[0])
    if k.shape[0]:
        diff = last[1] - w_off[k[0]]
        print(
            f"live estimator/speed at t = {last[0] / 1e9:.3f} s: {last[1]:.12f} rad/s; offline "
            f"on the recorded samples: {w_off[k[0]]:.12f} rad/s (difference {diff:.1e})"
        )


def _has_recorder() -> bool:
    import importlib.util

    return importlib.util.find_spec("sensorless_speed_ros.nodes.bag_recorder") is not None


def _f(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.4f}"


def _progress(m: Monitor, elapsed: float | None) -> None:
    t = m.truth[-1][0] if m.truth else 0.0
    w = m.truth[-1][1] if m.truth else float("nan")
    w_hat = m.speed[-1][1] if m.speed else float("nan")
    lead = f"[{elapsed:5.1f} s]" if elapsed is not None else "[done   ]"
    print(
        f"{lead} sim t = {t:7.2f} s  omega = {w:8.4f}  omega_hat = {w_hat:8.4f}  "
        f"diagnostics {m.diag[0]} {m.diag[1]}",
        flush=True,
    )


if __name__ == "__main__":
    sys.exit(main())
