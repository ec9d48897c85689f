"""Acceptance of the comparison cases: every method converges on the matched voltage,
the frequency methods stay within 1e-7 relative whatever the parameter mismatch."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from records import simulated
from sensorless_speed.cases import BASE, TRUE, cases
from sensorless_speed.estimators import ESTIMATORS, estimate
from sensorless_speed.methods import names
from sensorless_speed.params import EstimatorParams

CASES = cases(Path(__file__).resolve().parents[2] / "config")


@pytest.fixture(scope="module")
def base_run():
    return simulated(BASE, TRUE, CASES["R_x0.5"][1], sample_rate=1000.0)


def _final_rel(s, motor, method):
    r = estimate(s.t, s.i_ab, s.v_ab, motor, EstimatorParams(method=method))
    tail = s.t >= s.t[-1] - 1.0
    w = np.mean(s.omega[tail])
    return abs(w - np.mean(r.omega_hat[tail])) / w


@pytest.mark.parametrize("case", [c for c in CASES if "_x" in c])
@pytest.mark.parametrize("method", names(kernel_step="frequency"))
def test_frequency_methods_ignore_parameter_mismatch(base_run, case, method):
    # 9e-9 measured (the start-up's tail); and the mismatch changes nothing at all
    assert _final_rel(base_run, CASES[case][2], method) < 1e-7
    s, p = base_run, EstimatorParams(method=method)
    wrong = estimate(s.t, s.i_ab, s.v_ab, CASES[case][2], p).omega_hat
    np.testing.assert_array_equal(wrong, estimate(s.t, s.i_ab, s.v_ab, TRUE, p).omega_hat)


def test_every_method_converges_on_matched_voltage():
    sc, drive, motor, *_ = CASES["matched_voltage"]
    s = simulated(sc, TRUE, drive, sample_rate=1000.0)
    for method in ESTIMATORS:
        assert _final_rel(s, motor, method) < 5e-3, method


def test_foc_cases_come_from_their_params_files():
    sc, drive, est_motor, plant, rate, _ = CASES["foc_idle_load_step_ipm"]
    assert (drive.mode, drive.converter, rate) == ("foc", "pwm", 4000.0)
    assert (plant.Ld, plant.Lq, plant.scaling) == (0.036, 0.051, "amplitude_invariant")
    assert est_motor.Lq == 0.051 and sc.load_values[-1] == 7.0
    assert CASES["foc_idle_load_step_ipm_zoh"][1].converter == "zoh"
