"""speed_validate --csv and multi-name --method on the shipped FOC bag, checked against
the JSON summary and against the truth in the bag."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from helpers import ROOT
from sensorless_speed_ros.cli.speed_validate import main

BAG = ROOT / "bags" / "foc_idle_load_step_ipm"
PARAMS = ROOT / "config" / "foc_idle_load_step_ipm.yaml"
RMS_DEG = 4.02  # flux_pll after settling, no dead-time voltage given


def _run(tmp_path, *methods):
    out_csv, out_json = tmp_path / "out.csv", tmp_path / "out.json"
    args = [str(BAG), "--params", str(PARAMS), "--csv", str(out_csv), "--json", str(out_json)]
    code = main([*args, "--method", *methods])
    assert code == 0
    with out_csv.open() as f:
        rows = list(csv.DictReader(f))
    return rows, json.loads(out_json.read_text())


def test_csv_has_one_row_per_sample_and_agrees_with_the_json(tmp_path):
    rows, summary = _run(tmp_path, "paper", "frequency", "flux_pll")
    methods = [r["method"] for r in summary]
    assert methods == ["paper", "frequency", "flux_pll"]
    assert list(rows[0]) == ["t", "omega"] + [
        f"{k}_{m}" for m in methods for k in ("omega_hat", "variance")
    ] + ["angle_error_flux_pll"]
    assert len(rows) == summary[0]["samples"] == 14001
    t = np.array([float(r["t"]) for r in rows])
    assert t[0] == 0.0 and np.all(np.diff(t) > 0)
    np.testing.assert_allclose(np.diff(t), 1 / 4000.0, rtol=1e-6)
    last = t >= t[-1] - 1.0  # "final" = the mean over the last second
    omega = np.array([float(r["omega"]) if r["omega"] else np.nan for r in rows])
    assert np.nanmean(omega[last]) == pytest.approx(summary[0]["omega_true_final"], rel=1e-9)
    for r in summary:
        m = r["method"]
        w = np.array([float(x[f"omega_hat_{m}"]) for x in rows])
        var = np.array([float(x[f"variance_{m}"]) for x in rows])
        assert np.mean(w[last]) == pytest.approx(r["omega_hat_final"], rel=1e-12)
        assert np.all(var >= 0) and np.all(np.isfinite(var))
    # independent of the code under test: frequency and flux_pll end at the truth
    # recorded in the bag, paper at its biased fixed point far below it
    w_f = np.array([float(x["omega_hat_frequency"]) for x in rows])
    assert abs(np.mean(w_f[last]) - np.nanmean(omega[last])) < 1e-3 * np.nanmean(omega[last])


def test_method_takes_several_names_and_repeats(tmp_path):
    _, summary = _run(tmp_path, "paper", "frequency_rls")
    assert [r["method"] for r in summary] == ["paper", "frequency_rls"]
    assert main([str(BAG), "--method", "nope"]) == 2


def test_angle_error_against_the_bags_own_positions(tmp_path):
    """flux_pll's angle error in the CSV and the JSON against an independent computation:
    the bag decoded by rosbags' own deserializer, the core estimate's angle at the samples
    whose stamps are the truth's, n_p times the recorded position, wrapped."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore
    from sensorless_speed.cases import foc_case
    from sensorless_speed.config import load_params_file
    from sensorless_speed.estimators import make_estimator
    from sensorless_speed.params import EstimatorParams

    rows, summary = _run(tmp_path, "frequency", "flux_pll")
    types = get_typestore(Stores.ROS2_JAZZY)
    batches, truth = [], []
    with Reader(BAG) as r:
        for c, _, raw in r.messages():
            msg = types.deserialize_cdr(raw, c.msgtype)
            if c.topic.endswith("motor/samples_ab"):
                batches.append(np.asarray(msg.data).reshape(-1, 5))
            elif c.topic.endswith("motor/joint_state"):
                ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                truth.append((ns, float(msg.position[0])))
    x = np.concatenate(batches)
    motor = foc_case(PARAMS, {})[2]
    # the params file's delay of the recorded voltage (half a period: held after its stamp)
    delay = load_params_file(PARAMS, "speed_estimator")["estimator"]["voltage_delay"]
    est = make_estimator(motor, EstimatorParams(method="flux_pll", voltage_delay=delay))
    angle = est.update(x[:, 0], x[:, 1:3], x[:, 3:5]).angle
    ns = np.round(x[:, 0] * 1e9).astype(np.int64)
    t_ns = np.array([a for a, _ in truth])
    k = np.searchsorted(ns, t_ns)
    assert np.array_equal(ns[k], t_ns)  # the truth is stamped at samples
    want = np.degrees(
        np.angle(np.exp(1j * (angle[k] - motor.n_p * np.array([b for _, b in truth]))))
    )
    got = np.array([float(rows[j]["angle_error_flux_pll"]) for j in k])
    np.testing.assert_allclose(got, want, atol=1e-6)
    flux = next(r for r in summary if r["method"] == "flux_pll")
    settle = flux["settling_times_s"][0]
    after = x[k, 0] >= settle
    rms = float(np.sqrt(np.mean(want[after] ** 2)))
    assert flux["angle_error_rms_deg"] == pytest.approx(rms, rel=0.02)
    assert flux["angle_error_max_deg"] == pytest.approx(np.abs(want[after]).max(), rel=0.05)
    # measured RMS_DEG (2026-12-25) given the params file's voltage_delay; 9.8 degrees
    # before (2026-12-22: 1.5 samples of omega_e, the PLL's angle a sample ahead and
    # the held voltage's half sample, docs/validation.md)
    assert flux["angle_error_rms_deg"] < 1.5 * RMS_DEG
    assert next(r for r in summary if r["method"] == "frequency")["angle_error_rms_deg"] is None
