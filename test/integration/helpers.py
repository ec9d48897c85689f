"""Helpers of the integration tests: DDS domains, rclpy contexts, child processes.

Every test gets a ROS_DOMAIN_ID of its own and DDS stays on loopback. Child
processes are started in their own session and stopped by their PID, on
success and on failure.
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor

ROOT = Path(__file__).resolve().parents[2]
INSTALL_LIB = ROOT / "install" / "sensorless_speed_ros" / "lib" / "sensorless_speed_ros"
_ids = itertools.count(1)
#: ROS domain ids the tests may use: Fast DDS allows 0-232; 41-49 are the Makefile's.
_DOMAINS = [d for d in range(1, 231) if not 41 <= d <= 49]
_LOCK_DIR = Path(os.environ.get("TMPDIR", "/tmp")) / "sensorless_speed_domains"
_held: dict[int, object] = {}


def new_domain_id() -> int:
    """A domain id no other test holds, in this run or any concurrent one.

    Each id is claimed with an exclusive lock file (fcntl) held until
    :func:`release_domain_id` or the end of the process, so two test runs side
    by side (the flake check, two developers' CI) never share a domain.
    """
    import fcntl

    _LOCK_DIR.mkdir(parents=True, exist_ok=True)
    start = (os.getpid() * 7 + next(_ids)) % len(_DOMAINS)
    for k in range(len(_DOMAINS)):
        d = _DOMAINS[(start + k) % len(_DOMAINS)]
        if d in _held:
            continue
        f = open(_LOCK_DIR / f"{d}.lock", "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _held[d] = f
        return d
    raise RuntimeError("every ROS domain id is held by a test")


def release_domain_id(domain: int) -> None:
    """Give a domain id back (closing its lock file releases the lock)."""
    f = _held.pop(domain, None)
    if f is not None:
        f.close()


def ros_env(domain: int) -> dict:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env["PYTHONUNBUFFERED"] = "1"
    return env


class RosContext:
    """An rclpy context on its own domain, with an executor of the chosen kind."""

    def __init__(self, domain: int, executor: str = "single"):
        self.domain = domain
        self.context = rclpy.Context()
        rclpy.init(args=[], context=self.context, domain_id=domain)
        cls = MultiThreadedExecutor if executor == "multi" else SingleThreadedExecutor
        self.executor = cls(context=self.context)
        self.nodes = []

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def spin_until(self, cond, timeout: float, step: float = 0.01) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=step)
            if cond():
                return True
        return cond()

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def close(self) -> None:
        for n in self.nodes:
            self.executor.remove_node(n)
            n.destroy_node()
        self.executor.shutdown()
        rclpy.shutdown(context=self.context)


class Proc:
    """A child process started in a new session and stopped by its PID."""

    def __init__(self, args: list[str], env: dict, log: Path):
        self.log_path = log
        self._log = open(log, "w")
        self.proc = subprocess.Popen(
            args, env=env, stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True
        )
        self.pid = self.proc.pid

    @classmethod
    def module(cls, module: str, ros_args: list[str], env: dict, log: Path) -> Proc:
        return cls([sys.executable, "-m", module, "--ros-args", *ros_args], env, log)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def wait(self, timeout: float) -> int:
        return self.proc.wait(timeout)

    def signal(self, sig: int) -> None:
        if self.alive():
            os.kill(self.pid, sig)

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT, then SIGKILL after ``timeout``; returns the exit code."""
        if self.alive():
            os.kill(self.pid, signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.kill(self.pid, signal.SIGKILL)
                self.proc.wait(5)
        if not self._log.closed:
            self._log.close()
        return self.proc.returncode

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text()


def params(values: dict) -> list[str]:
    """ROS arguments ``-p name:=value`` for each item (values as ROS would parse them)."""
    out: list[str] = []
    for name, value in values.items():
        if isinstance(value, bool):
            value = "true" if value else "false"
        out += ["-p", f"{name}:={value}"]
    return out


#: motor_sim settings of the short paper_step runs (3 s, step at 2 s, batches of 50).
SHORT_STEP = {
    "scenario.name": "paper_step",
    "scenario.duration": "3.0",
    "scenario.step_time": "2.0",
    "batch_size": "50",
}


class DiagProbe:
    """The newest diagnostics values of every node, by status name (``node: name``)."""

    def __init__(self, ctx: RosContext):
        from diagnostic_msgs.msg import DiagnosticArray

        self.node = ctx.add(rclpy.create_node("diag_probe", context=ctx.context))
        self.last: dict[str, dict[str, str]] = {}
        #: (level, message) of the newest status, by status name
        self.status: dict[str, tuple[int, str]] = {}
        self.node.create_subscription(DiagnosticArray, "diagnostics", self._cb, 100)

    def _cb(self, msg) -> None:
        for st in msg.status:
            self.last[st.name] = {kv.key: kv.value for kv in st.values}
            self.status[st.name] = (st.level[0], st.message)

    def value(self, node: str, key: str, default: float = -1.0) -> float:
        for name, values in self.last.items():
            if name.startswith(node) and key in values:
                try:
                    return float(values[key])
                except ValueError:
                    return default
        return default


def wait_for_output(proc: Proc, text: str, timeout: float) -> bool:
    """Poll a child's output until ``text`` appears (a readiness line) or it exits."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if text in proc.output():
            return True
        if not proc.alive():
            return text in proc.output()
        time.sleep(0.05)
    return False


def wait_recorded(
    ctx: RosContext, probe: DiagProbe, counts: dict[str, int], timeout: float
) -> bool:
    """Spin until the recorder's diagnostics report at least ``counts`` per topic."""
    return ctx.spin_until(
        lambda: all(probe.value("bag_recorder", f"messages {t}") >= n for t, n in counts.items()),
        timeout,
    )


def write_foreign_bag(
    path, s, *, phase: bool, voltage: bool, topics=("/drive/i_abc", "/drive/u_ref")
):
    """Samples ``s`` as another stack records them: its own topic names, phase values
    (``phase``) with a zero sequence, a JointState with two joints (``rotor_joint``)."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from sensorless_speed.frames import inverse_clarke

    from sensorless_speed_ros import bag as bg
    from sensorless_speed_ros import convert as cv

    w = bg.open_writer(path)
    vec = "geometry_msgs/msg/Vector3Stamped"
    ci = bg.add_topic(w, topics[0], vec)
    cvv = bg.add_topic(w, topics[1], vec) if voltage else None
    ct = bg.add_topic(w, "/joint_states", "sensor_msgs/msg/JointState")
    frame = "stator_abc" if phase else "stator_ab"
    for k, t in enumerate(s.t.tolist()):
        ns = cv.sec_to_ns(t)
        for conn, x in ((ci, s.i_ab[k]), (cvv, s.v_ab[k])):
            if conn is None:
                continue
            if phase:  # phase values with a zero-sequence part of 0.1 the drive measures
                a, b, c = inverse_clarke(x[0], x[1], 0.1)
            else:
                a, b, c = x[0], x[1], 0.0
            m = cv.vector3_stamped(ns, a, b, frame)
            m.vector.z = float(c)
            w.write(conn, ns, serialize_message(m))
        if k % 10 == 0:
            js = JointState()
            js.header.stamp = cv.time_msg(ns)
            js.name = ["wheel", "rotor_joint"]
            js.position = [0.0, float(s.theta[k])]
            js.velocity = [123.0, float(s.omega[k])]
            js.effort = []  # as many stacks publish it (rclpy pads its end)
            w.write(ct, ns, serialize_message(js))
    w.close()
