"""speed_validate's angle error (validation.py): the estimate's electrical angle against
n_p times the truth's position, wrapped, after the first settling.

Independent expectations: shifting the truth's position by delta shifts the error by
exactly -n_p delta (the estimate is unchanged); one pole pitch (2 pi / n_p) shifts
nothing; a method without an angle, or a truth without a position, gives None. On the
paper's steady case flux_pll's angle is within 0.15 degrees.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from sensorless_speed.params import EstimatorParams
from sensorless_speed.validation import validate_stream


def _items(s, shift=0.0, positions=True, truth_every=10):
    ns = np.round(s.t * 1e9).astype(np.int64)
    k = slice(None, None, truth_every)
    theta = s.theta[k] + shift if positions else None
    yield ("truth", ns[k], s.omega[k], theta)
    for a in range(0, len(ns), 5000):
        yield ("samples", ns[a : a + 5000], s.i_ab[a : a + 5000], s.v_ab[a : a + 5000])


def _rows(motor, s, tmp_path, **kw):
    tmp_path.mkdir(parents=True, exist_ok=True)
    v = validate_stream(
        _items(s, **kw), motor, EstimatorParams(), ["flux_pll", "frequency"], directory=tmp_path
    )
    try:
        rows = {r["method"]: r for r in v.rows}
        csv = tmp_path / "v.csv"
        v.write_csv(csv)
        head = csv.read_text().splitlines()[0].split(",")
        data = np.genfromtxt(csv, delimiter=",", skip_header=1)
    finally:
        v.close()
    return rows, head, data


def test_flux_pll_angle_error_on_the_steady_case_and_its_shifts(motor, steady_60, tmp_path):
    base, head, data = _rows(motor, steady_60, tmp_path / "a")
    assert base["frequency"]["angle_error_rms_deg"] is None  # no angle
    rms0 = base["flux_pll"]["angle_error_rms_deg"]
    # measured 0.092 degrees electrical (2026-12-25); 3.34 before, about one sample of
    # omega_e (60 rad/s x 1 ms = 3.44 degrees): the PLL's angle was its prediction for
    # the next sample (tracking.pll_step). The paper's drive records point samples of a
    # continuous voltage: no delay to give
    one_sample = math.degrees(60.0 * 1e-3)
    assert rms0 < 0.15 < 0.05 * one_sample, rms0
    assert base["flux_pll"]["angle_error_max_deg"] >= rms0
    assert head[-1] == "angle_error_flux_pll" and "angle_error_frequency" not in head
    col0 = data[:, -1]
    delta = 0.05  # rad mechanical: n_p delta = 0.15 rad = 8.59 degrees electrical
    shifted, _, data1 = _rows(motor, steady_60, tmp_path / "b", shift=delta)
    col1 = data1[:, -1]
    ok = np.isfinite(col0) & np.isfinite(col1)
    expected = -math.degrees(motor.n_p * delta)
    np.testing.assert_allclose((col1 - col0)[ok], expected, atol=1e-9)
    rms1 = shifted["flux_pll"]["angle_error_rms_deg"]
    assert abs(rms1 - abs(expected)) <= rms0 + 1e-9  # |e - d| within |e| of |d|
    # one pole pitch: the same electrical angle, the same error
    pitch, _, data2 = _rows(motor, steady_60, tmp_path / "c", shift=2 * math.pi / motor.n_p)
    np.testing.assert_allclose(data2[:, -1][ok], col0[ok], atol=1e-6)
    assert pitch["flux_pll"]["angle_error_rms_deg"] == pytest.approx(rms0, abs=1e-6)


def test_no_position_no_angle_error(motor, steady_60, tmp_path):
    rows, head, _ = _rows(motor, steady_60, tmp_path, positions=False)
    assert rows["flux_pll"]["angle_error_rms_deg"] is None
    assert rows["flux_pll"]["angle_error_max_deg"] is None
    assert not [h for h in head if h.startswith("angle_error")]


#: The electrical angle error [deg RMS] above 0.1 pu, from 0.5 s on, of the methods with an
#: angle, given the recorded voltage's delay (half a period: the suite's FOC simulator
#: records the voltage it holds over the period after the stamp) and the inverter's
#: dead-time voltage; measured 2026-12-25 (without the delay flux_pll 1.57, 0.57, 4.46,
#: 2.11 degrees). Before the PLL's angle was the sample's (tracking.pll_step) and the
#: delay was placed in the step (tracking.hold_fraction), flux_pll's were 1.13, 0.21,
#: 0.46 and 0.76 given 1.5 periods, which made up for the PLL's one.
ANGLE_RMS_DEG = {
    ("foc_idle_load_step_ipm", True): {"flux_pll": 0.224, "hybrid": 0.182},
    ("foc_idle_load_step", False): {"flux_pll": 0.218, "hybrid": 0.089},
    ("foc_robot_joint", True): {"flux_pll": 0.225, "hybrid": 0.86},
    ("foc_ramps_ipm", True): {"flux_pll": 0.167, "hybrid": 0.484},
}


def _angle_rms_deg(s, motor, plant, fs, u_dt, method, periods, v_ab=None):
    """The method's electrical angle error [deg RMS] from 0.5 s on, above 0.1 pu, given
    the dead-time voltage and a voltage delay of ``periods`` sample periods."""
    from sensorless_speed.estimators import make_estimator

    p = EstimatorParams(method=method, voltage_delay=periods / fs, dead_time_voltage=u_dt)
    b = make_estimator(motor, p).update(s.t, s.i_ab, s.v_ab if v_ab is None else v_ab)
    w_e = plant.n_p * s.omega
    e = np.degrees(np.angle(np.exp(1j * (b.angle - plant.n_p * s.theta))))
    sel = (s.t > 0.5) & (np.abs(w_e) > 0.1 * np.abs(w_e).max())
    return float(np.sqrt(np.mean(e[sel] ** 2)))


@pytest.mark.parametrize(("config", "pwm"), list(ANGLE_RMS_DEG))
def test_the_virtual_encoders_angle_given_the_voltages_delay(config, pwm):
    from records import foc_record

    s, motor, plant, drive, _, fs = foc_record(config)
    assert (drive.converter == "pwm") == pwm
    u_dt = drive.u_dc * drive.dead_time * fs
    for method, measured in ANGLE_RMS_DEG[(config, pwm)].items():
        rms = {k: _angle_rms_deg(s, motor, plant, fs, u_dt, method, k) for k in (0.0, 0.5, 1.5)}
        assert rms[0.5] < 1.5 * measured, (method, rms)
        # the record's own delay is the best one: none, or a drive's computational
        # period on top, is worse (measured 2.6-23x)
        assert rms[0.5] < 0.7 * min(rms[0.0], rms[1.5]), (method, rms)


def test_the_shipped_foc_configs_give_their_records_delay():
    """Every config/foc_*.yaml hands speed_validate and the nodes the delay of the voltage
    its simulator records (held over the period after its stamp: half a period)."""
    from records import CONFIG
    from sensorless_speed.config import load_params_file
    from sensorless_speed.simulate import recorded_voltage_delay

    files = sorted(CONFIG.glob("foc_*.yaml"))
    assert len(files) >= 10
    for f in files:
        rate = float(load_params_file(f, "motor_sim")["sample_rate"])
        est = load_params_file(f, "speed_estimator")["estimator"]
        want = recorded_voltage_delay("foc", rate)
        assert want == 0.5 / rate
        assert est["voltage_delay"] == pytest.approx(want, rel=1e-12), f.name


def test_a_voltage_recorded_a_period_before_it_acts():
    """A drive that records the reference it applies a period later (1.5 periods from the
    stamp to the middle of its hold): the IPM's record with each voltage stamped one
    sample early. Given voltage_delay 1.5 / f_s the observers integrate it as held
    (tracking.hold_fraction), pair the step's flux with the current and the signs of a
    period later (interpolated for hybrid, extrapolated for flux_pll) and take the period
    out of the angle (tracking.angle_lead): measured 0.88 (flux_pll) and 0.17 (hybrid)
    degrees RMS, for 3.47 and 4.31 given the simulator's half period, and 0.22 / 0.18 on
    the record as it is (test above; before the current and the signs were placed:
    1.27 / 0.31)."""
    from records import foc_record

    s, motor, plant, drive, _, fs = foc_record("foc_idle_load_step_ipm")
    u_dt = drive.u_dc * drive.dead_time * fs
    early = np.vstack([s.v_ab[1:], s.v_ab[-1:]])  # the voltage acting a period later
    measured = {"flux_pll": 0.884, "hybrid": 0.168}
    for method, value in measured.items():
        rms = {k: _angle_rms_deg(s, motor, plant, fs, u_dt, method, k, early) for k in (0.5, 1.5)}
        assert rms[1.5] < 1.5 * value, (method, rms)
        assert rms[1.5] < 0.5 * rms[0.5], (method, rms)
