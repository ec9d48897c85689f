"""Params files read as ROS 2 reads them: the offline reader against rcl's own parser.

Each spelling is written into a params file, read by a live node (rclpy's
--params-file goes through rcl_yaml_param_parser, in C) and by
:func:`sensorless_speed.config.load_params_file`. Both must give the same
value of the same type, or both must refuse the file. Then the suite's own
parameters: a file speed_estimator takes, speed_validate takes with the same
motor and estimator values.
"""

from __future__ import annotations

import math

import pytest
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from sensorless_speed.config import flatten, load_params_file
from sensorless_speed.params import ParameterError
from sensorless_speed_ros.cli import speed_validate
from sensorless_speed_ros.nodes.speed_estimator import SpeedEstimatorNode

SPELLINGS = [
    "6e-05",
    "6E-05",
    "1e3",
    "1.0e+3",
    "3",
    "-2",
    "+3",
    "0",
    "010",
    "0x1A",
    "1.",
    ".5",
    "-.5",
    ".inf",
    "-.inf",
    ".Inf",
    ".nan",
    "true",
    "True",
    "yes",
    "on",
    "Off",
    "n",
    "abc",
    "'6e-05'",
    '"3"',
    "'true'",
    "1_000",
    "12abc",
    "1e",
    "[1, 2, 3]",
    "[1.5, 2.5]",
    "[6e-05, 1e3]",
    "[a, b]",
    "[true, false]",
    "[1, 2.5]",
    "[1, a]",
    "[]",
]


def _live(path, node_name: str, domain: int) -> dict | None:
    """The node's parameters as rcl read them from the file; None when rcl refused it."""
    ctx = rclpy.Context()
    try:
        rclpy.init(args=["--ros-args", "--params-file", str(path)], context=ctx, domain_id=domain)
    except (RCLError, RuntimeError):
        return None
    try:
        try:
            node = rclpy.create_node(
                node_name, context=ctx, automatically_declare_parameters_from_overrides=True
            )
        except ValueError:  # rcl read it, the node cannot declare it (an empty list)
            return None
        try:
            return {
                n: p.value
                for n, p in node._parameters.items()
                if n not in ("use_sim_time", "start_type_description_service")
            }
        finally:
            node.destroy_node()
    finally:
        ctx.try_shutdown()


def _offline(path, node_name: str) -> dict | None:
    try:
        return flatten(load_params_file(path, node_name))
    except ParameterError:
        return None


def _same(a, b) -> bool:
    if isinstance(a, (list, tuple)) or isinstance(b, (list, tuple)):
        return (
            isinstance(a, (list, tuple))
            and isinstance(b, (list, tuple))
            and len(a) == len(b)
            and all(_same(x, y) for x, y in zip(a, b))
        )
    if type(a) is not type(b):
        return False
    if isinstance(a, float) and math.isnan(a):
        return math.isnan(b)
    return a == b


@pytest.mark.parametrize("spelling", SPELLINGS)
def test_a_spelling_reads_as_ros2_reads_it(spelling, tmp_path, domain):
    path = tmp_path / "p.yaml"
    path.write_text(f"probe_node:\n  ros__parameters:\n    value: {spelling}\n")
    live = _live(path, "probe_node", domain)
    offline = _offline(path, "probe_node")
    if live is None or "value" not in live:
        assert offline is None or "value" not in offline, (spelling, offline)
        return
    assert offline is not None, (spelling, live)
    assert _same(offline["value"], live["value"]), (spelling, offline["value"], live["value"])


MOTOR_L = ["6e-05", "3e-5", "0.0034", "1", "2", ".inf", "-1e-3", "'6e-05'", "1e-3"]


@pytest.mark.parametrize("spelling", MOTOR_L)
def test_the_estimator_and_speed_validate_take_a_file_alike(spelling, tmp_path, domain):
    """What speed_estimator accepts speed_validate accepts, with equal values; what
    one refuses the other refuses."""
    path = tmp_path / "est.yaml"
    path.write_text(
        "speed_estimator:\n  ros__parameters:\n"
        f"    motor: {{L: {spelling}, lambda_m: 2.2e-3, n_p: 21, R: 1e-1}}\n"
        "    estimator: {method: frequency, filter_T: 1e-3}\n"
    )
    ctx = rclpy.Context()
    live = None
    try:
        rclpy.init(args=["--ros-args", "--params-file", str(path)], context=ctx, domain_id=domain)
        try:
            node = SpeedEstimatorNode(context=ctx)
        except ParameterError:
            node = None
        if node is not None:
            live = (node.cfg["motor"], node.cfg["estimator"])
            node.destroy_node()
    finally:
        ctx.try_shutdown()
    try:
        motor, est, _ = speed_validate.load_settings(path)
        offline = (motor, est)
    except ParameterError:
        offline = None
    assert (live is None) == (offline is None), (spelling, live, offline)
    if live is not None:
        assert live == offline
