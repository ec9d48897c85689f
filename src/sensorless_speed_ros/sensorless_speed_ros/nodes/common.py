"""Shared plumbing of the nodes: parameters, QoS, diagnostics, the main loop."""

from __future__ import annotations

import gc
import math
import os
import signal
import sys
import threading
from collections.abc import Callable, Mapping
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensorless_speed.config import load_params_file, unflatten
from sensorless_speed.params import ParameterError

#: Parameters every node accepts besides its own.
_BUILTIN = {"use_sim_time", "start_type_description_service"}

# Levels as ints (DiagnosticStatus stores them as one byte).
OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR", STALE: "STALE"}


def data_qos(depth: int) -> QoSProfile:
    """Reliable, keep-last ``depth``: measurements and estimates."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE
    )


def input_qos(depth: int = 0) -> QoSProfile:
    """What the suite's subscribers ask for: reliable, KEEP_ALL (``depth`` 0) or keep-last.

    KEEP_ALL lets a KEEP_ALL publisher (bag_player) be held back by DDS while the
    reader's queue is full instead of overrunning it; from a keep-last publisher
    nothing changes but the reader's capacity (its resource limits, about 5000
    samples with rmw_fastrtps either way).
    """
    if depth <= 0:
        return QoSProfile(
            history=HistoryPolicy.KEEP_ALL, depth=1, reliability=ReliabilityPolicy.RELIABLE
        )
    return data_qos(depth)


class SuiteParams:
    """Parameters from a flat default table, validated (a mixin for Node and LifecycleNode).

    Parameters given in a params file or with ``-p`` are declared from the
    overrides first, so that unknown names are caught instead of ignored.
    """

    def _declare_suite_parameters(
        self, name: str, defaults: Mapping[str, Any], open_prefixes: tuple = ()
    ) -> None:
        dyn = ParameterDescriptor(dynamic_typing=True)
        for key, value in defaults.items():
            if not self.has_parameter(key):
                self.declare_parameter(key, value, dyn)
        known = set(defaults) | _BUILTIN
        for pname in self._parameters:
            if pname in known or pname.startswith("qos_overrides."):
                continue
            if any(pname.startswith(p) for p in open_prefixes):
                continue
            raise ParameterError(f"{pname} is not a parameter of {name}")

    def param_tree(self) -> dict[str, Any]:
        """All parameters as a nested dict (``motor.L`` -> tree['motor']['L'])."""
        flat = {n: p.value for n, p in self._parameters.items() if n not in _BUILTIN}
        return unflatten(flat)

    def validate_on_set(self, check: Callable[[dict[str, Any]], None]) -> None:
        """Refuse set_parameters whose result ``check`` rejects (with its reason)."""

        def callback(params) -> SetParametersResult:
            tree = self.param_tree()
            for p in params:
                node = tree
                *parents, leaf = p.name.split(".")
                for q in parents:
                    node = node.setdefault(q, {})
                node[leaf] = p.value
            try:
                check(tree)
            except (ParameterError, ValueError, TypeError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            return SetParametersResult(successful=True)

        self.add_on_set_parameters_callback(callback)


class SuiteNode(SuiteParams, Node):
    """A node whose parameters come from a flat default table and are validated."""

    def __init__(
        self, name: str, defaults: Mapping[str, Any], open_prefixes: tuple = (), **kwargs: Any
    ):
        Node.__init__(self, name, automatically_declare_parameters_from_overrides=True, **kwargs)
        self._declare_suite_parameters(name, defaults, open_prefixes)


class SubscriberGate:
    """Opens once ``needed`` subscribers are matched and have acknowledged a first message.

    The publisher side sees a match before the reader side has matched the
    writer, so a match alone does not prove delivery. The node publishes its
    first message once :meth:`ready` says the match is there, then calls
    :meth:`confirm`: reliable delivery retransmits that message until the
    readers acknowledge it, which they can only do once they know the writer.
    No fixed settle time is guessed.
    """

    def __init__(self, needed: int):
        self.needed = needed
        self.open = needed <= 0

    def ready(self, matched: int) -> bool:
        """True when the subscribers are matched (publish the first message then)."""
        return self.open or matched >= self.needed

    def confirm(self, publishers, logger, timeout_s: float = 10.0) -> bool:
        """Wait until every matched reader acknowledged what was published; opens the gate."""
        from rclpy.duration import Duration

        ok = all(p.wait_for_all_acked(Duration(seconds=timeout_s)) for p in publishers)
        if not ok:
            logger.warning(f"subscribers did not acknowledge within {timeout_s:g} s; going on")
        self.open = True
        return ok


def number(
    tree: Mapping[str, Any],
    key: str,
    kind: type = float,
    minimum: float | None = None,
    strict: bool = False,
) -> float | int:
    """A finite number parameter (an integer for kind=int) >= minimum (> when strict)."""
    v = tree.get(key)
    bad = (
        isinstance(v, bool)
        or not isinstance(v, (int, float))
        or not math.isfinite(v)
        or (kind is int and not float(v).is_integer())
    )
    if not bad and minimum is not None:
        bad = v <= minimum if strict else v < minimum
    if bad:
        bound = "" if minimum is None else f" {'>' if strict else '>='} {minimum:g}"
        what = "an integer" if kind is int else "a finite number"
        raise ParameterError(f"{key} must be {what}{bound}, got {v!r}")
    return kind(v)


def subscriber_wait(tree: Mapping[str, Any], key: str = "wait_for_subscribers") -> int:
    """How many matched subscribers a publisher waits for: true = 1, false = 0, or a count."""
    v = tree.get(key)
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, int) and v >= 0:
        return v
    raise ParameterError(f"{key} must be true, false or a number of subscribers >= 0, got {v!r}")


def flag(tree: Mapping[str, Any], key: str) -> bool:
    """A boolean parameter."""
    v = tree.get(key)
    if not isinstance(v, bool):
        raise ParameterError(f"{key} must be true or false, got {v!r}")
    return v


def diagnostic_array(
    node: Node, name: str, level: int, message: str, values: Mapping[str, Any]
) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = node.get_clock().now().to_msg()
    st = DiagnosticStatus()
    st.level = bytes([level])
    st.name = f"{node.get_name()}: {name}"
    st.message = message
    st.hardware_id = "pmsm"
    st.values = [KeyValue(key=k, value=_fmt(v)) for k, v in values.items()]
    msg.status = [st]
    return msg


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)
    return str(v)


def check_params_files(argv: list[str], node_name: str) -> None:
    """Read every ``--params-file`` safely first, so a bad file gives one clear line.

    rcl's own parser would otherwise fail inside rclpy.init with a traceback.
    """
    for k, arg in enumerate(argv):
        if arg == "--params-file" and k + 1 < len(argv):
            load_params_file(argv[k + 1], node_name)


def make_executor(kind: str = "single"):
    """rclpy's SingleThreadedExecutor (``single``) or its C++ EventsExecutor (``events``).

    The EventsExecutor dispatches from C++ without rebuilding a wait set of every
    entity on each wake-up (about 0.3 ms of Python for the estimator's entities);
    ``SENSORLESS_EXECUTOR=single|events`` in the environment overrides ``kind``.
    """
    kind = os.environ.get("SENSORLESS_EXECUTOR", kind)
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    return SingleThreadedExecutor()


def run(
    make_node: Callable[[], Node],
    prog: str,
    args: list[str] | None = None,
    executor: str = "single",
) -> int:
    """Init rclpy, build the node, spin until it is done or signalled; exit code.

    An invalid parameter or params file ends the process with exit code 2 and
    one line on stderr. SIGINT and SIGTERM stop the node cleanly (exit code 0).
    """
    argv = list(args if args is not None else sys.argv)
    try:
        check_params_files(argv, prog)
        rclpy.init(args=argv)
    except ParameterError as exc:
        print(f"{prog}: invalid parameter: {exc}", file=sys.stderr, flush=True)
        return 2
    except RCLError as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"{prog}: invalid arguments: {first}", file=sys.stderr, flush=True)
        return 2
    node = None
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    code = 0
    try:
        try:
            node = make_node()
        except ParameterError as exc:
            print(f"{prog}: invalid parameter: {exc}", file=sys.stderr, flush=True)
            return 2
        except OSError as exc:  # e.g. a bag that cannot be created on a full disk
            where = f"{exc.filename}: " if exc.filename else ""
            print(f"{prog}: {where}{exc.strerror or exc}", file=sys.stderr, flush=True)
            return 2
        spinner = make_executor(executor)
        spinner.add_node(node)
        # Objects made at start-up (modules, messages, the node) stay alive for
        # good; freezing them keeps the garbage collector's pauses short.
        gc.collect()
        gc.freeze()
        while not stop.is_set() and not getattr(node, "done", False):
            spinner.spin_once(timeout_sec=0.05)
        if hasattr(node, "finish"):
            node.finish()
        code = int(getattr(node, "exit_code", 0))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code
