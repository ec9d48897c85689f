"""A synchronous reluctance motor (no magnet: lambda_m = 0): the parameter-free methods'
claim, "only n_p needed", on a motor of another class (motulator's 6.7-kW SyRM,
config/foc_synrm.yaml), not the ones they were developed on. The drive keeps a 5-A
magnetizing current at light load (a reluctance motor has no flux, so no voltage, at
zero current); the model-based methods refuse a motor without a magnet."""

from __future__ import annotations

import pytest
from records import foc_record
from sensorless_speed.cases import FOC_WINDOWS
from sensorless_speed.estimators import estimate, make_estimator
from sensorless_speed.methods import names
from sensorless_speed.metrics import window_errors
from sensorless_speed.params import EstimatorParams, ParameterError

#: The largest relative error measured in the idle, after-load and after-speed-step
#: windows (2026-12-22, seeds 0 and 5): asserted at 1.5x.
MEASURED = {
    "frequency": {"idle": 0.00279, "after load step": 0.00148, "after speed step": 0.00064},
    "frequency_rls": {"idle": 0.0028, "after load step": 0.00148, "after speed step": 0.00041},
}


@pytest.mark.parametrize("seed", [0, 5])
@pytest.mark.parametrize("method", names(kernel_step="frequency"))
def test_parameter_free_methods_on_a_reluctance_motor(method, seed):
    s, motor, plant, drive, _, _ = foc_record("foc_synrm", seed=seed)
    assert plant.lambda_m == 0.0 and plant.Ld > plant.Lq
    assert drive.magnetizing_current == 5.0
    r = estimate(s.t, s.i_ab, s.v_ab, motor, EstimatorParams(method=method))
    err = window_errors(s.t, r.omega_hat, s.omega, FOC_WINDOWS)
    for window, measured in MEASURED[method].items():
        assert err[window] < 1.5 * measured, (window, err[window])
        assert err[window] < 0.005  # the 0.5 % in steady windows


@pytest.mark.parametrize("method", names(model_based=True))
def test_model_based_methods_refuse_a_motor_without_a_magnet(method):
    motor = foc_record("foc_synrm")[2]
    with pytest.raises(ParameterError, match="lambda_m > 0"):
        make_estimator(motor, EstimatorParams(method=method))


#: A second reluctance motor, held out (Malekian et al., IEEE AMC 2008: n_p 4, 0.57 ohm,
#: 10.1 / 4.1 mH, 0.8 mkg m^2, 8 kHz, 1 us dead time, config/foc_synrm_small.yaml): the
#: largest relative error measured (2026-12-22, seeds 0 and 5), asserted at 1.5x.
MEASURED_SMALL = {
    "frequency": {"idle": 0.00104, "after load step": 0.000354, "after speed step": 0.000302},
    "frequency_rls": {"idle": 0.00104, "after load step": 0.000219, "after speed step": 0.000155},
}


@pytest.mark.parametrize("seed", [0, 5])
@pytest.mark.parametrize("method", names(kernel_step="frequency"))
def test_parameter_free_methods_on_a_second_reluctance_motor(method, seed):
    s, motor, plant, _, _, _ = foc_record("foc_synrm_small", seed=seed)
    assert plant.lambda_m == 0.0 and plant.n_p == 4 and motor.n_p == 4
    r = estimate(s.t, s.i_ab, s.v_ab, motor, EstimatorParams(method=method))
    err = window_errors(s.t, r.omega_hat, s.omega, FOC_WINDOWS)
    for window, measured in MEASURED_SMALL[method].items():
        assert err[window] < 1.5 * measured, (window, err[window])
