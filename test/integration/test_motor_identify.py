"""motor_identify on bags: record (here: write) a drive, identify, estimate with the result.

The params file it writes is read back by the offline tools' own reader and by
speed_validate, which then runs flux_pll on the same bag to the truth.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from records import simulated
from sensorless_speed.config import load_params_file
from sensorless_speed.params import DriveParams, EstimatorParams, MotorParams
from sensorless_speed.scenarios import make_scenario, scenario_from_mapping
from sensorless_speed_ros.cli import motor_identify, speed_validate

from sensorless_speed_ros import bag as bg
from sensorless_speed_ros import convert as cv

CONFIG = Path(__file__).resolve().parents[2] / "config"


def write_bag(path: Path, s, voltage: bool = True, truth: bool = True) -> Path:
    """The suite's layout: current and voltage pairs (or current alone), truth at 1/4 rate."""
    w = bg.open_writer(path)
    ci = bg.add_topic(w, cv.TOPIC_CURRENT, bg.SUITE_TOPICS[cv.TOPIC_CURRENT])
    cvv = bg.add_topic(w, cv.TOPIC_VOLTAGE, bg.SUITE_TOPICS[cv.TOPIC_VOLTAGE]) if voltage else None
    ct = bg.add_topic(w, cv.TOPIC_TRUTH, bg.SUITE_TOPICS[cv.TOPIC_TRUTH]) if truth else None
    il, vl = s.i_ab.tolist(), s.v_ab.tolist()
    for k, t in enumerate(s.t.tolist()):
        ns = cv.sec_to_ns(t)
        w.write(ci, ns, serialize_message(cv.vector3_stamped(ns, *il[k])))
        if cvv is not None:
            w.write(cvv, ns, serialize_message(cv.vector3_stamped(ns, *vl[k])))
        if ct is not None and k % 4 == 0:
            msg = cv.joint_state_msg(ns, s.theta[k], s.omega[k], s.tau_e[k])
            w.write(ct, ns, serialize_message(msg))
    w.close()
    return path


def params_file(path: Path, motor: dict) -> Path:
    inner = ", ".join(f"{k}: {v}" for k, v in motor.items())
    path.write_text(f"speed_estimator:\n  ros__parameters:\n    motor: {{{inner}}}\n")
    return path


@pytest.fixture(scope="module")
def ipm_bag(tmp_path_factory):
    sim = load_params_file(CONFIG / "foc_idle_load_step_ipm.yaml", "motor_sim")
    motor = MotorParams.from_mapping(sim["motor"])
    s = simulated(
        scenario_from_mapping(sim["scenario"]),
        motor,
        DriveParams.from_mapping(sim["drive"]),
        sim["sample_rate"],
    )
    return write_bag(tmp_path_factory.mktemp("bags") / "ipm", s), motor


def test_identify_then_estimate_with_the_written_file(ipm_bag, tmp_path, capsys):
    bag, motor = ipm_bag
    given = params_file(tmp_path / "np.yaml", {"n_p": 3, "scaling": "amplitude_invariant"})
    out = tmp_path / "found.yaml"
    assert motor_identify.main([str(bag), "--params", str(given), "--out", str(out)]) == 0
    printed = capsys.readouterr()
    # a table row per identified parameter with its standard error
    rows = printed.out.splitlines()
    for name in ("lambda_m", "R", "L_q", "L_d"):
        assert any(line.startswith(name) for line in rows), printed.out
    assert f"wrote {out}" in printed.err
    section = load_params_file(out, "speed_estimator")
    found = MotorParams.from_mapping(section["motor"])  # the estimators' own reader
    assert found.n_p == 3 and found.scaling == "amplitude_invariant"
    assert found.lambda_m == pytest.approx(motor.lambda_m, rel=0.02)
    assert found.R == pytest.approx(motor.R, rel=0.10)
    # salient: both inductances written (L_q -2.6 %, L_d -2.3 %: README)
    assert found.Lq == pytest.approx(motor.Lq, rel=0.05)
    assert found.Ld == pytest.approx(motor.Ld, rel=0.10)
    assert "is not in the file" not in printed.err  # R, L and lambda_m are all there
    # the inverter's dead-time voltage, for flux_pll: u_dc t_dead f_s in closed form
    drive = DriveParams.from_mapping(
        load_params_file(CONFIG / "foc_idle_load_step_ipm.yaml", "motor_sim")["drive"]
    )
    est = EstimatorParams.from_mapping(section["estimator"])  # the estimators' own reader
    u_dt = drive.u_dc * drive.dead_time * 4000.0
    assert est.dead_time_voltage == pytest.approx(u_dt, rel=0.2)
    report = tmp_path / "v.json"
    rc = speed_validate.main(
        [str(bag), "--params", str(out), "--method", "flux_pll", "--json", str(report)]
    )
    assert rc == 0
    (row,) = json.loads(report.read_text())
    assert abs(row["final_error"]) < 1e-3 * abs(row["omega_true_final"])


def test_held_value_and_use_truth(ipm_bag, tmp_path, capsys):
    bag, motor = ipm_bag
    given = params_file(tmp_path / "p.yaml", {"n_p": 3, "R": 3.6})
    out = tmp_path / "found.yaml"
    rc = motor_identify.main([str(bag), "--params", str(given), "--out", str(out), "--use-truth"])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "held" in printed and "the recording's truth" in printed
    section = load_params_file(out, "speed_estimator")["motor"]
    assert section["R"] == 3.6
    # with the true speed the salient motor's L_d is separated from L_q
    assert section["L_d"] == pytest.approx(motor.Ld, rel=0.10)
    assert section["L_q"] == pytest.approx(motor.Lq, rel=0.05)


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    return err[-1]


def test_unusable_inputs_exit_2_with_one_line(ipm_bag, tmp_path, capsys):
    bag, _ = ipm_bag
    no_np = params_file(tmp_path / "none.yaml", {"R": 3.6})
    assert motor_identify.main([str(bag), "--params", str(no_np)]) == 2
    assert "n_p is required" in _one_line(capsys)

    good = params_file(tmp_path / "np.yaml", {"n_p": 3})
    assert motor_identify.main([str(tmp_path / "missing"), "--params", str(good)]) == 2
    assert "missing" in _one_line(capsys)

    assert motor_identify.main([str(bag), "--params", str(good), "--topic", "x"]) == 2
    assert "ROLE=TOPIC" in _one_line(capsys)

    # a motor at standstill: current and voltage, no rotation
    sc = make_scenario(
        "foc_idle_load_step",
        duration=0.5,
        speed_times=(0.0,),
        speed_values=(0.0,),
        load_times=(0.0,),
        load_values=(0.0,),
    )
    s = simulated(sc, MotorParams(), DriveParams(mode="foc", u_dc=150.0, i_max=20.0), 4000.0)
    still = write_bag(tmp_path / "still", s)
    out = tmp_path / "still.yaml"
    assert motor_identify.main([str(still), "--params", str(good), "--out", str(out)]) == 2
    assert "nothing to identify" in _one_line(capsys)
    assert not out.exists()

    # current without voltage (a copy: the simulated record is shared and read-only)
    s = dataclasses.replace(s, v_ab=np.zeros_like(s.v_ab))
    novolt = write_bag(tmp_path / "novolt", s, voltage=False, truth=False)
    assert motor_identify.main([str(novolt), "--params", str(good)]) == 2
    assert "no voltage" in _one_line(capsys)
    assert motor_identify.main([str(still), "--params", str(good), "--use-truth"]) == 2


def test_the_installed_executable_runs(ipm_bag, tmp_path):
    bag, motor = ipm_bag
    given = params_file(tmp_path / "np.yaml", {"n_p": 3})
    out = tmp_path / "exe.yaml"
    proc = subprocess.run(
        ["motor_identify", str(bag), "--params", str(given), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    lam = load_params_file(out, "speed_estimator")["motor"]["lambda_m"]
    assert lam == pytest.approx(motor.lambda_m, rel=0.02)
    assert np.isfinite(lam)


def test_a_missing_parameter_is_said_with_the_default_it_would_leave(tmp_path, capsys):
    """No load after the start-up: L is not identified (the start-up's acceleration
    current at the record's start identifies R); the file says, and the run says, that
    L is missing and which default speed_estimator would take instead."""
    sc = make_scenario(
        "foc_idle_load_step",
        duration=1.5,
        speed_times=(0.0,),
        speed_values=(25.0,),
        load_times=(0.0,),
        load_values=(0.0,),
    )
    motor = MotorParams(f=0.0, tau_l=0.0)
    s = simulated(sc, motor, DriveParams(mode="foc", u_dc=150.0, i_max=20.0), 4000.0)
    bag = write_bag(tmp_path / "idle", s)
    given = params_file(tmp_path / "np.yaml", {"n_p": 3})
    out = tmp_path / "idle.yaml"
    assert motor_identify.main([str(bag), "--params", str(given), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "note: L is not in the file: speed_estimator would take its default" in err
    text = out.read_text()
    assert "# L is not in the file" in text
    section = load_params_file(out, "speed_estimator")["motor"]
    assert set(section) == {"lambda_m", "R", "n_p"}
    assert section["R"] == pytest.approx(motor.R, rel=0.10)
    assert section["lambda_m"] == pytest.approx(motor.lambda_m, rel=0.02)
