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
    assert len(tests) == 1
    real = testing.simulated_drive
    # the example's own call, on this test's private domain
    scope["simulated_drive"] = lambda **kw: real(domain_id=domain, **kw)
    tests[0]()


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
