"""The traction bench (config/foc_traction.yaml): a traction-class interior PMSM (Brosch
et al., IEEE TPEL 36(1), 2021: 18 mOhm, L_q / L_d = 3.2, 144 A on MTPA at 0.6 pu) whose
speed a dynamometer imposes, at 10 kHz with 2 us of dead time (6 V a phase, as large as
the back-EMF at 0.1 pu), seed 3 (the config's is 0). The frequency methods read n_p only.

What the presence test and the comb's noise-free length bought (issue 39, item 2): at
idle the drive regulates a zero current whose noise flips the dead-time voltage at every
sample, and the voltage reference is a signal within its per-sample noise. Measured on
seed 3 (2026-12-22): every sample at 0.1 pu idle carries a rate (8 % before), and
frequency's largest error is 0.52 % at 0.2 pu idle and 0.42 % at 0.1 pu (2.84 % and
1.98 % before, measured with the torque steps then rising over 2 ms); the loaded ramp at
1 pu/s 0.25 % (unchanged). Asserted at 1.5x.
What it does not do yet: the ramp corners and torque steps at 0.1-0.2 pu (the window
table of docs/results.md; issue 39 is open).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from records import CONFIG, foc_record, simulated
from sensorless_speed.cases import CASE_WINDOWS, foc_case
from sensorless_speed.estimators import estimate
from sensorless_speed.methods import names
from sensorless_speed.metrics import window_errors
from sensorless_speed.params import EstimatorParams
from sensorless_speed.simulate import recorded_voltage_delay

SEED = 3
MEASURED = {"idle 0.2 pu": 0.00521, "idle 0.1 pu": 0.00421, "ramp 1 pu/s": 0.00247}


def test_frequency_methods_at_idle_under_dead_time_and_on_the_loaded_ramp():
    # one test (one worker), the record up to the end of the 0.1-pu idle (3.45 of 4.2 s at
    # 10 kHz: 9 s to simulate)
    s, motor, _plant, drive, _, fs = foc_record("foc_traction", seed=SEED, duration=3.45)
    assert drive.dead_time * drive.u_dc * fs == pytest.approx(6.0)  # the dead-time voltage
    idle = (s.t >= 2.95) & (s.t < 3.4)  # 0.1 pu, current zero
    windows, floor = CASE_WINDOWS["foc_traction"]
    for method in names(kernel_step="frequency"):
        r = estimate(s.t, s.i_ab, s.v_ab, motor, EstimatorParams(method=method))
        assert r.excited[idle].mean() > 0.99, method
        if method == "frequency":
            err = window_errors(s.t, r.omega_hat, s.omega, windows, floor)
            for window, measured in MEASURED.items():
                assert err[window] < 1.5 * measured, (window, err[window])


def test_flux_pll_holds_its_angle_through_torque_steps_given_the_model():
    """flux_pll given the true model, the dead-time voltage (6 V) and the record's voltage
    delay (half a period), at an operating point of no case (0.15 pu, 0 -> 200 A at 0.3 s,
    200 -> 100 A at 0.55 s, seed 5): its observer's gradient step (tracking.flux_step)
    keeps the angle within 0.48 degrees from 20 ms after the step (with the radial
    correction of before it slid to 177 degrees: 20.5 % in the first 80 ms after the
    step, 243 % after it, 51 and 56 % after the step down). Measured (2026-12-25): 1.56 %
    from 20 ms, 0.016 % from 100 ms, 0.093 % and 0.076 % after the step down; asserted at
    1.5x (the angle at 0.75 degrees)."""
    sc, drive, motor, plant, fs, _ = foc_case(CONFIG / "foc_traction.yaml", {})
    sc = replace(
        sc,
        duration=0.8,
        speed_times=(0.0,),
        speed_values=(47.12,),
        current_times=(0.0, 0.3, 0.3, 0.55, 0.55),
        current_values=(0.0, 0.0, 200.0, 200.0, 100.0),
    )
    s = simulated(sc, plant, drive, fs, seed=5)
    windows = (
        ("+20 ms", 0.32, 0.4),
        ("+100 ms", 0.4, 0.55),
        ("down +20 ms", 0.57, 0.65),
        ("down +100 ms", 0.65, None),
    )
    u_dt = drive.u_dc * drive.dead_time * fs
    p = EstimatorParams(
        method="flux_pll",
        dead_time_voltage=u_dt,
        voltage_delay=recorded_voltage_delay("foc", fs),
    )
    r = estimate(s.t, s.i_ab, s.v_ab, motor, p)
    err = window_errors(s.t, r.omega_hat, s.omega, windows, 0.0)
    measured = {
        "+20 ms": 0.01557,
        "+100 ms": 0.00016,
        "down +20 ms": 0.00093,
        "down +100 ms": 0.00076,
    }
    for window, value in measured.items():
        assert err[window] < 1.5 * value, (window, err[window])
    angle = np.angle(np.exp(1j * (r.angle - motor.n_p * s.theta)))[s.t > 0.32]
    assert np.degrees(np.abs(angle)).max() < 1.5 * 0.48
