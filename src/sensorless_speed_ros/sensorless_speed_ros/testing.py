"""The suite inside your own tests: motor_sim and speed_estimator in-process.

For the integration tests of a stack that uses the speed estimate: both nodes
run in the test's own process, on its own rclpy context and executor, on a
private DDS domain kept on loopback, and what they publish is collected::

    from sensorless_speed_ros.testing import simulated_drive

    def test_my_controller_gets_a_speed():
        with simulated_drive(
            sim={"scenario.name": "paper_step", "scenario.duration": 3.0},
            estimator={"estimator.method": "frequency"},
        ) as drive:
            assert drive.run_to_end(timeout=60.0)
            assert abs(drive.speed[-1][1] - drive.truth[-1][1]) < 0.01 * drive.truth[-1][1]

A scenario of the suite's (or your drive's) params file runs as the nodes run it:
``simulated_drive(params_file="config/foc_idle_load_step.yaml", sim={"scenario.duration":
1.0})`` reads the file's ``motor_sim`` and ``speed_estimator`` sections (``/**`` merged in
first, as ``--params-file`` does), and ``sim=`` / ``estimator=`` override single
parameters. The harness still runs the simulator as fast as it computes and waits
for its subscribers (:data:`HARNESS`) unless ``sim=`` says otherwise.

Add your own nodes with ``drive.add(node)`` (make them with
``context=drive.context``); they share the executor, so ``drive.spin_until``
runs them too. As a pytest fixture: ``pytest_plugins =
["sensorless_speed_ros.testing"]`` in your conftest.py gives ``simulated_drive_rig``
(the defaults above; a test parametrises it by calling
:func:`simulated_drive` itself).

The domain: ``domain_id`` if given, else one in 150-229 that no other
simulated_drive on this machine holds (claimed with a lock file in
$TMPDIR/sensorless_speed_domains; keep your other DDS traffic off 150-229).
``ROS_AUTOMATIC_DISCOVERY_RANGE`` is set to LOCALHOST for the process when
unset: nothing leaves the machine.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

#: what the simulator runs when the caller does not say (a short, fast run)
SIM_DEFAULTS: dict[str, Any] = {
    "scenario.name": "paper_step",
    "scenario.duration": 3.0,
    "scenario.step_time": 2.0,
    "real_time_factor": 0.0,
    "batch_size": 50,
    "wait_for_subscribers": True,
}
ESTIMATOR_DEFAULTS: dict[str, Any] = {"diagnostics_period": 0.25}
#: what the harness needs of the simulator whatever a params file says (``sim=`` may
#: still override): no waiting on the wall clock, no sample before the estimator listens
HARNESS: dict[str, Any] = {"real_time_factor": 0.0, "wait_for_subscribers": True}


@dataclass
class Drive:
    """A running pair of nodes and what they published (see the module docstring).

    Attributes
    ----------
    speed : list of (stamp [ns], omega_hat [rad/s])
        estimator/speed, in arrival order.
    truth : list of (stamp [ns], omega [rad/s])
        motor/joint_state, the simulator's true speed.
    diagnostics : list of (level, message, values)
        The estimator's diagnostics (values as strings, as published).
    """

    context: Any
    executor: Any
    sim: Any
    estimator: Any
    speed: list = field(default_factory=list)
    truth: list = field(default_factory=list)
    diagnostics: list = field(default_factory=list)
    _nodes: list = field(default_factory=list)

    def add(self, node):
        """Spin another node (made with ``context=drive.context``) with these."""
        self._nodes.append(node)
        self.executor.add_node(node)
        return node

    def spin_until(self, cond: Callable[[], bool], timeout: float) -> bool:
        """Spin until ``cond()`` holds or ``timeout`` [s] passes; returns cond()."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)
            if cond():
                return True
        return cond()

    def run_to_end(self, timeout: float = 60.0) -> bool:
        """Spin until the scenario ended and its last sample's estimate, its last truth and
        a diagnostics report of every sample have arrived here."""
        from sensorless_speed.simulate import sample_time

        from . import convert as cv

        sim = self.sim
        total, fs = sim.total, sim.cfg["sample_rate"]
        every = sim.cfg["truth_every"]
        last = sim.origin_ns + cv.sec_to_ns(sample_time(total - 1, fs))
        last_truth = sim.origin_ns + cv.sec_to_ns(sample_time((total - 1) // every * every, fs))

        def done() -> bool:
            return bool(
                sim.done
                and self.speed
                and self.speed[-1][0] == last
                and self.truth
                and self.truth[-1][0] == last_truth
                and self.diagnostics
                and self.diagnostics[-1][2].get("samples_in") == str(total)
            )

        return self.spin_until(done, timeout)


#: where domain claims are kept (one lock file a domain, as the suite's own tests do)
_LOCK_DIR = os.path.join(os.environ.get("TMPDIR", "/tmp"), "sensorless_speed_domains")


def _claim_domain():
    """(domain id, lock file) of a domain in 150-229 that no other run on this machine holds."""
    import fcntl

    os.makedirs(_LOCK_DIR, exist_ok=True)
    for k in range(80):
        d = 150 + (os.getpid() + k) % 80
        f = open(os.path.join(_LOCK_DIR, f"{d}.lock"), "w")  # held open: the lock
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        return d, f
    raise RuntimeError("no free DDS domain in 150-229 (every one is claimed)")


def _base_parameters(params_file) -> tuple[dict[str, Any], dict[str, Any]]:
    """(simulator, estimator) parameters before the caller's overrides."""
    if params_file is None:
        return dict(SIM_DEFAULTS), dict(ESTIMATOR_DEFAULTS)
    from sensorless_speed.config import flatten, load_params_file
    from sensorless_speed.params import ParameterError

    sections = []
    for node in ("motor_sim", "speed_estimator"):
        try:
            sections.append(flatten(load_params_file(params_file, node)))
        except ParameterError as exc:
            if "has no section" not in str(exc):
                raise
            sections.append({})
    if not any(sections):
        raise ParameterError(
            f"params file {params_file} has neither a motor_sim nor a speed_estimator section"
        )
    sim_file, est_file = sections
    # a file of the estimator's alone (motor_identify's output) runs the default scenario
    return {**(sim_file or SIM_DEFAULTS), **HARNESS}, {**ESTIMATOR_DEFAULTS, **est_file}


@contextmanager
def simulated_drive(
    sim: dict[str, Any] | None = None,
    estimator: dict[str, Any] | None = None,
    domain_id: int | None = None,
    params_file: str | os.PathLike | None = None,
) -> Iterator[Drive]:
    """motor_sim and speed_estimator in this process; yields a :class:`Drive`.

    Parameters
    ----------
    sim, estimator : dict
        Parameters of the two nodes by their ROS names (``motor.L``,
        ``scenario.name``, ``estimator.method``...), over the params file's (or,
        without one, :data:`SIM_DEFAULTS` and :data:`ESTIMATOR_DEFAULTS`); a bad
        value raises ParameterError.
    params_file : path, optional
        A ROS 2 params file with ``motor_sim`` and ``speed_estimator`` sections, as
        ``--params-file`` gives the nodes; :data:`HARNESS` applies over its
        simulator section. A file that cannot be read raises ParameterError.
    domain_id : int, optional
        The DDS domain (module docstring).
    """
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import TwistWithCovarianceStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from . import convert as cv
    from .nodes.common import data_qos
    from .nodes.motor_sim import MotorSimNode
    from .nodes.speed_estimator import SpeedEstimatorNode

    sim_base, est_base = _base_parameters(params_file)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    claim = None
    if domain_id is None:
        domain_id, claim = _claim_domain()
    context = rclpy.Context()
    rclpy.init(args=[], context=context, domain_id=int(domain_id))
    executor = SingleThreadedExecutor(context=context)
    nodes = []
    drive = None
    try:

        def params(defaults, given):
            merged = {**defaults, **(given or {})}
            return [Parameter(k, value=v) for k, v in merged.items()]

        est = SpeedEstimatorNode(context=context, parameter_overrides=params(est_base, estimator))
        nodes.append(est)
        listener = rclpy.create_node("sensorless_testing_listener", context=context)
        nodes.append(listener)
        drive = Drive(context, executor, None, est)
        listener.create_subscription(
            TwistWithCovarianceStamped,
            cv.TOPIC_SPEED,
            lambda m: drive.speed.append((cv.stamp_ns(m.header.stamp), m.twist.twist.angular.z)),
            data_qos(10000),
        )

        def on_truth(m):
            w = cv.parse_truth(m)
            if w is not None:
                drive.truth.append((cv.stamp_ns(m.header.stamp), w))

        listener.create_subscription(JointState, cv.TOPIC_TRUTH, on_truth, data_qos(10000))

        def on_diag(m):
            for st in m.status:
                if st.name.startswith(est.get_name()):
                    values = {kv.key: kv.value for kv in st.values}
                    drive.diagnostics.append((st.level[0], st.message, values))

        listener.create_subscription(DiagnosticArray, cv.TOPIC_DIAGNOSTICS, on_diag, 50)
        for n in (est, listener):
            executor.add_node(n)
        # the simulator last: it waits for its subscriber, and the listener must be
        # matched to estimator/speed before the first estimate (volatile QoS)
        if not drive.spin_until(lambda: est.pub_speed.get_subscription_count() > 0, 30.0):
            raise RuntimeError("the listener did not match estimator/speed within 30 s")
        drive.sim = MotorSimNode(context=context, parameter_overrides=params(sim_base, sim))
        nodes.append(drive.sim)
        executor.add_node(drive.sim)
        yield drive
    finally:
        for n in drive._nodes if drive is not None else []:
            executor.remove_node(n)  # the caller's nodes: the caller destroys them
        for n in nodes:
            executor.remove_node(n)
            n.destroy_node()
        executor.shutdown()
        context.try_shutdown()
        if claim is not None:
            claim.close()  # releases the lock


try:  # the pytest fixture, for pytest_plugins = ["sensorless_speed_ros.testing"]
    import pytest

    @pytest.fixture
    def simulated_drive_rig():
        """A :class:`Drive` with the defaults (paper_step, 3 s, as fast as it computes)."""
        with simulated_drive() as drive:
            yield drive

except ImportError:  # pytest is not needed to use simulated_drive
    pass
