"""speed_validate's angle error (validation.py): the estimate's electrical angle against
n_p times the truth's position, wrapped, after the first settling.

Independent expectations: shifting the truth's position by delta shifts the error by
exactly -n_p delta (the estimate is unchanged); one pole pitch (2 pi / n_p) shifts
nothing; a method without an angle, or a truth without a position, gives None. On the
paper's steady case flux_pll's angle lags by about one sample of omega_e.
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
    # measured 3.34 degrees electrical (2026-12-22): about one sample of omega_e
    # (60 rad/s x 1 ms = 3.44 degrees), the lag the issue measured live on paper_step
    one_sample = math.degrees(60.0 * 1e-3)
    assert 0.9 * one_sample < rms0 < 1.05 * one_sample, rms0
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


#: flux_pll's electrical angle error [deg RMS] above 0.1 pu, from 0.5 s on, given the
#: recorded voltage's delay (1.5 periods: the suite's drive computes its reference a
#: period ahead and holds it over the next) and the inverter's dead-time voltage;
#: measured 2026-12-22 (without the delay: 5.8, 1.6, 12.3, 6.5 degrees).
ANGLE_RMS_DEG = {
    ("foc_idle_load_step_ipm", True): 1.13,
    ("foc_idle_load_step", False): 0.21,
    ("foc_robot_joint", True): 0.46,
    ("foc_ramps_ipm", True): 0.76,
}


@pytest.mark.parametrize(("config", "pwm"), list(ANGLE_RMS_DEG))
def test_the_virtual_encoders_angle_given_the_voltages_delay(config, pwm):
    from records import foc_record
    from sensorless_speed.estimators import make_estimator

    s, motor, plant, drive, _, fs = foc_record(config)
    assert (drive.converter == "pwm") == pwm
    u_dt = drive.u_dc * drive.dead_time * fs
    rms = {}
    for delay in (0.0, 1.5 / fs):
        p = EstimatorParams(method="flux_pll", voltage_delay=delay, dead_time_voltage=u_dt)
        b = make_estimator(motor, p).update(s.t, s.i_ab, s.v_ab)
        w_e = plant.n_p * s.omega
        e = np.degrees(np.angle(np.exp(1j * (b.angle - plant.n_p * s.theta))))
        sel = (s.t > 0.5) & (np.abs(w_e) > 0.1 * np.abs(w_e).max())
        rms[delay] = float(np.sqrt(np.mean(e[sel] ** 2)))
        # the speed is the same whatever the delay: only the angle moves
        if delay == 0.0:
            w0 = b.omega_hat
        else:
            np.testing.assert_array_equal(b.omega_hat, w0)
    assert rms[1.5 / fs] < 1.5 * ANGLE_RMS_DEG[(config, pwm)], rms
    assert rms[1.5 / fs] < 0.5 * rms[0.0], rms  # the delay is most of what was left
