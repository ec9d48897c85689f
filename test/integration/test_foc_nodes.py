"""motor_sim under FOC: the params file of the salient motor, live == the core simulator."""

from __future__ import annotations

import numpy as np
from helpers import ROOT
from rclpy.parameter import Parameter
from sensorless_speed.config import flatten, load_params_file
from sensorless_speed.params import DriveParams, MotorParams
from sensorless_speed.scenarios import scenario_from_mapping
from sensorless_speed.simulate import simulate
from sensorless_speed_ros.nodes.common import data_qos
from sensorless_speed_ros.nodes.motor_sim import MotorSimNode
from std_msgs.msg import Float64MultiArray

CONFIG = ROOT / "config" / "foc_idle_load_step_ipm.yaml"


def test_foc_params_file_runs_live_exactly_like_the_core(ros_single):
    import rclpy

    tree = load_params_file(CONFIG, "motor_sim")
    tree["scenario"]["duration"] = 0.5
    tree.update(real_time_factor=0.0, wait_for_subscribers=1)
    overrides = [Parameter(k, value=v) for k, v in flatten(tree).items()]
    rows: list[np.ndarray] = []
    probe = ros_single.add(rclpy.create_node("probe", context=ros_single.context))
    probe.create_subscription(
        Float64MultiArray,
        "motor/samples_ab",
        lambda m: rows.append(np.asarray(m.data).reshape(-1, 5)),
        data_qos(1000),
    )
    sim = ros_single.add(MotorSimNode(context=ros_single.context, parameter_overrides=overrides))
    n = int(0.5 * 4000) + 1
    assert ros_single.spin_until(lambda: sum(len(r) for r in rows) >= n, timeout=60.0)
    live = np.vstack(rows)
    assert sim.cfg["drive"].mode == "foc" and sim.cfg["motor"].salient
    s = simulate(
        scenario_from_mapping(tree["scenario"]),
        MotorParams.from_mapping(tree["motor"]),
        DriveParams.from_mapping(tree["drive"]),
        sample_rate=4000.0,
        seed=0,
    )
    np.testing.assert_array_equal(live[:, 0], s.t)
    np.testing.assert_array_equal(live[:, 1:3], s.i_ab)
    np.testing.assert_array_equal(live[:, 3:5], s.v_ab)
    # the PWM drive with 2 us dead time and a 12-bit ADC: the quantisation shows
    lsb = tree["drive"]["current_lsb"]
    a = live[:, 1]
    assert np.allclose(a / lsb, np.round(a / lsb), atol=1e-6)
