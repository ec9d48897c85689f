"""No warning reaches a user on a normal run of a tool: each executable as a user starts it,
with Python's runtime and user warnings turned into errors, on the shipped data."""

from __future__ import annotations

import shutil
import subprocess

import pytest
from helpers import INSTALL_LIB, ROOT, ros_env

BAG = ROOT / "bags" / "foc_idle_load_step_ipm"
PARAMS = ROOT / "config" / "foc_idle_load_step_ipm.yaml"


def _run(args: list[str], env: dict) -> subprocess.CompletedProcess:
    env = {**env, "PYTHONWARNINGS": "error::RuntimeWarning,error::UserWarning"}
    return subprocess.run(
        [str(INSTALL_LIB / args[0]), *args[1:]],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_speed_validate_and_motor_identify_print_no_warning(domain, tmp_path):
    env = ros_env(domain)
    np_only = tmp_path / "np.yaml"
    np_only.write_text("speed_estimator:\n  ros__parameters:\n    motor: {n_p: 3}\n")
    runs = {
        "speed_validate": _run(
            [
                "speed_validate",
                str(BAG),
                "--params",
                str(PARAMS),
                "--method",
                "all",
                "--csv",
                str(tmp_path / "v.csv"),
                "--plot",
                str(tmp_path / "v.png"),
            ],
            env,
        ),
        "motor_identify": _run(
            [
                "motor_identify",
                str(BAG),
                "--params",
                str(np_only),
                "--out",
                str(tmp_path / "m.yaml"),
            ],
            env,
        ),
    }
    for name, r in runs.items():
        assert r.returncode == 0, (name, r.stderr[-2000:])
        assert "Warning" not in r.stderr, (name, r.stderr[-2000:])


@pytest.mark.parametrize("tool", ["bag_reindex"])
def test_bag_reindex_prints_no_warning(domain, tmp_path, tool):
    bag = tmp_path / "bag"
    shutil.copytree(BAG, bag)
    r = _run([tool, str(bag), "-o", str(tmp_path / "out")], ros_env(domain))
    assert "Warning" not in r.stderr, r.stderr[-2000:]
    assert r.returncode == 0, r.stderr[-2000:]
