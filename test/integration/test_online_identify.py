"""speed_estimator's online identification (``identify.online``): the IPM under FOC
(config/foc_idle_load_step_ipm.yaml) simulated in-process; the node fits its window in a
worker process, publishes the model on estimator/motor_model, hands it to ``hybrid``
(configured with only n_p: Table 1's defaults, six times off in R and lambda_m) and writes
it on ~/save_model as a params file that reads back as the same motor.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from sensorless_speed.config import load_params_file
from sensorless_speed.params import MotorParams

ROOT = Path(__file__).resolve().parents[2]


def test_the_node_identifies_hands_over_and_saves_the_model(domain, tmp_path):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus
    from sensorless_speed_ros.testing import simulated_drive
    from std_srvs.srv import Trigger

    out = tmp_path / "online_motor.yaml"
    plant = MotorParams.from_mapping(
        load_params_file(ROOT / "config/foc_idle_load_step_ipm.yaml", "motor_sim")["motor"]
    )
    estimator = {
        "motor.n_p": plant.n_p,
        "motor.scaling": plant.scaling,
        # only n_p given: the estimator's other parameters are Table 1's defaults
        "motor.R": MotorParams().R,
        "motor.L": MotorParams().L,
        "motor.L_d": 0.0,
        "motor.L_q": 0.0,
        "motor.lambda_m": MotorParams().lambda_m,
        "estimator.method": "hybrid",
        "identify.online": True,
        "identify.window": 3.0,
        "identify.period": 0.5,
        "identify.out": str(out),
    }
    with simulated_drive(
        params_file=ROOT / "config/foc_idle_load_step_ipm.yaml",
        estimator=estimator,
        domain_id=domain,
    ) as drive:
        models = []
        node = rclpy.create_node("online_identify_probe", context=drive.context)
        node.create_subscription(
            DiagnosticStatus, "estimator/motor_model", lambda m: models.append(m), 10
        )
        client = node.create_client(Trigger, "speed_estimator/save_model")
        drive.add(node)
        try:
            assert drive.run_to_end(timeout=120.0)
            # the fits run in the worker: the node keeps estimating while they do
            assert drive.spin_until(lambda: any(m.level == b"\x00" for m in models), 120.0), [
                m.message for m in models
            ]
            est = drive.estimator
            values = {kv.key: float(kv.value) for kv in models[-1].values}
            assert abs(values["lambda_m"] / plant.lambda_m - 1) < 0.02, values
            # handed to hybrid: its model is the identified one now
            assert est.session.estimator.motor.lambda_m == pytest.approx(values["lambda_m"])
            assert est.last_status is not None
            assert drive.spin_until(lambda: client.service_is_ready(), 30.0)
            future = client.call_async(Trigger.Request())
            assert drive.spin_until(future.done, 30.0)
            reply = future.result()
            assert reply.success, reply.message
            assert reply.message == str(out)
        finally:
            node.destroy_node()
    written = MotorParams.from_mapping(load_params_file(out, "speed_estimator")["motor"])
    assert written.n_p == plant.n_p
    assert abs(written.lambda_m / plant.lambda_m - 1) < 0.02
