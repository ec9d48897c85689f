"""Bags of another drive stack: phase quantities, its own topic names, a JointState with
several joints, no voltage. Checked against the same samples in the suite's own layout."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import write_foreign_bag
from sensorless_speed.params import DriveParams, MotorParams
from sensorless_speed.scenarios import constant
from sensorless_speed.simulate import simulate
from sensorless_speed_ros.cli import speed_validate

from sensorless_speed_ros import bag as bg

FS = 1000.0


@pytest.fixture(scope="module")
def run():
    return simulate(constant(xi0=60.0, duration=6.0), MotorParams(), DriveParams(A0=24.5), FS)


def _validate(args, capsys):
    code = speed_validate.main([str(a) for a in args])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


ROLES = [
    "--topic",
    "current=/drive/i_abc",
    "--topic",
    "voltage=/drive/u_ref",
    "--topic",
    "truth=/joint_states",
]


def test_phase_quantities_and_remapped_topics_equal_the_native_layout(run, tmp_path, capsys):
    foreign, native = tmp_path / "foreign", tmp_path / "native"
    write_foreign_bag(foreign, run, phase=True, voltage=True)
    write_foreign_bag(
        native, run, phase=False, voltage=True, topics=("motor/current_ab", "motor/voltage_ab")
    )
    a = bg.read_samples(
        foreign,
        {"current": "/drive/i_abc", "voltage": "/drive/u_ref", "truth": "/joint_states"},
        "rotor_joint",
    )
    b = bg.read_samples(native, {"truth": "/joint_states"}, "rotor_joint")
    np.testing.assert_array_equal(a.ns, b.ns)
    np.testing.assert_allclose(a.i_ab, b.i_ab, rtol=0, atol=1e-12)  # Clarke, zero sequence out
    np.testing.assert_allclose(a.v_ab, b.v_ab, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(a.truth_omega, b.truth_omega)
    assert a.zero_current == pytest.approx(0.1) and b.zero_current is None
    code, out, err = _validate(
        [
            foreign,
            *ROLES,
            "--joint",
            "rotor_joint",
            "--method",
            "paper",
            "frequency",
            "--json",
            tmp_path / "f.json",
        ],
        capsys,
    )
    assert code == 0, err
    assert "| paper |" in out and "| frequency |" in out
    assert "zero-sequence part 0.1" in err
    import json

    rows = json.loads((tmp_path / "f.json").read_text())
    truth = float(np.mean(run.omega[run.t >= run.t[-1] - 1.0]))
    assert rows[0]["omega_true_final"] == pytest.approx(truth, rel=1e-6)
    assert rows[1]["omega_hat_final"] == pytest.approx(truth, rel=1e-5)


def test_several_joints_need_a_name(run, tmp_path, capsys):
    foreign = tmp_path / "foreign"
    write_foreign_bag(foreign, run, phase=True, voltage=True)
    code, _, err = _validate([foreign, *ROLES], capsys)
    assert code == 2 and "several joints (wheel, rotor_joint)" in err and "--joint" in err
    code, _, err = _validate([foreign, *ROLES, "--joint", "nope"], capsys)
    assert code == 2 and "--joint nope" in err
    code, _, err = _validate([foreign, "--topic", "current=/nothing"], capsys)
    assert code == 2 and "--topic current=/nothing: no such topic" in err
    code, _, err = _validate([foreign, "--topic", "speed=/x"], capsys)
    assert code == 2 and "ROLE=TOPIC" in err


def test_current_only_bag_runs_the_methods_that_need_no_voltage(run, tmp_path, capsys):
    path = tmp_path / "i_only"
    write_foreign_bag(path, run, phase=True, voltage=False)
    args = [
        path,
        "--topic",
        "current=/drive/i_abc",
        "--topic",
        "truth=/joint_states",
        "--joint",
        "rotor_joint",
    ]
    code, _, err = _validate(
        [*args, "--method", "frequency", "paper", "--json", tmp_path / "o.json"], capsys
    )
    assert code == 0, err
    assert "inputs: current only" in err and "skipping paper" in err
    import json

    rows = json.loads((tmp_path / "o.json").read_text())
    assert [r["method"] for r in rows] == ["frequency"]
    truth = float(np.mean(run.omega[run.t >= run.t[-1] - 1.0]))
    assert rows[0]["omega_hat_final"] == pytest.approx(truth, rel=1e-5)
    code, _, err = _validate([*args, "--method", "paper"], capsys)
    assert code == 2 and "needs the voltage" in err and len(err.strip().splitlines()) == 1
