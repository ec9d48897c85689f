"""sensorless_speed_ros.testing: the README's example runs as it stands, and the fixture."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from sensorless_speed.params import ParameterError

ROOT = Path(__file__).resolve().parents[2]
pytest_plugins = ["sensorless_speed_ros.testing"]


def _readme_example() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("## In your integration tests", 1)[1].split("\n## ", 1)[0]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_readme_example_runs_as_written(domain):
    import sensorless_speed_ros.testing as testing

    code = _readme_example()
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    tests = [v for k, v in scope.items() if k.startswith("test_") and callable(v)]
    assert len(tests) == 2
    real = testing.simulated_drive

    def on_this_domain(params_file=None, **kw):
        # the example's own call, on this test's private domain, from the repository root
        if params_file is not None:
            params_file = ROOT / params_file
        return real(domain_id=domain, params_file=params_file, **kw)

    scope["simulated_drive"] = on_this_domain
    for test in tests:
        test()


def test_the_drive_collects_what_the_nodes_published(domain):
    from sensorless_speed_ros.testing import simulated_drive

    with simulated_drive(
        sim={"scenario.duration": 2.0, "scenario.step_time": 1.0},
        estimator={"estimator.method": "paper"},
        domain_id=domain,
    ) as drive:
        assert drive.run_to_end(60.0)
        assert drive.sim.published == 2001
        assert int(drive.estimator.session.samples_in) == 2001
        assert drive.truth and drive.speed and drive.diagnostics
        assert drive.speed[-1][0] == 2_000_000_000  # the last sample's stamp


def test_a_bad_parameter_is_refused_with_its_name(domain):
    from sensorless_speed_ros.testing import simulated_drive

    with pytest.raises(ParameterError, match=r"estimator\.method"):
        with simulated_drive(estimator={"estimator.method": "nope"}, domain_id=domain):
            pass


def test_the_fixture(simulated_drive_rig):
    assert simulated_drive_rig.run_to_end(60.0)
    assert simulated_drive_rig.sim.published == simulated_drive_rig.sim.total


def test_a_params_file_runs_its_scenario_with_overrides(domain):
    """The FOC scenario's drive settings come from its params file (a 1-kHz default would
    refuse its 1256-rad/s current loop); sim= overrides one value of the file."""
    from sensorless_speed_ros.testing import simulated_drive

    with simulated_drive(
        params_file=ROOT / "config" / "foc_idle_load_step.yaml",
        sim={"scenario.duration": 0.5},
        domain_id=domain,
    ) as drive:
        assert drive.sim.cfg["sample_rate"] == 4000.0  # the file's, not SIM_DEFAULTS' 1 kHz
        assert drive.sim.cfg["real_time_factor"] == 0.0  # the harness's, over the file's 1.0
        assert drive.run_to_end(60.0)
        assert drive.sim.published == 2001  # 0.5 s at 4 kHz, the override
        assert drive.estimator.cfg["motor"].lambda_m == 0.4  # the file's estimator section
        # the file's FOC drive holds its 20-rad/s reference after the start (measured
        # 0.0009 rad/s off), and frequency follows it (measured 0.015 rad/s at 0.5 s)
        omega = drive.truth[-1][1]
        assert abs(omega - 20.0) < 0.002, omega
        assert abs(drive.speed[-1][1] - omega) < 0.03, drive.speed[-1][1]


def test_a_params_file_without_either_section_is_refused(tmp_path):
    from sensorless_speed_ros.testing import simulated_drive

    f = tmp_path / "other.yaml"
    f.write_text("bag_recorder:\n  ros__parameters: {output: x}\n")
    with pytest.raises(ParameterError, match="neither a motor_sim nor a speed_estimator"):
        with simulated_drive(params_file=f):
            pass
