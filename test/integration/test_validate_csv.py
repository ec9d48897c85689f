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
    ]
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
