"""A saturating q axis (sensorless_speed.saturation, Hinkkanen et al. 2017's q-axis model
with T = 1) against its closed forms, and the simulator's saturated equations against the
energy they must conserve."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from sensorless_speed.model import power_balance
from sensorless_speed.params import DriveParams, MotorParams, ParameterError
from sensorless_speed.saturation import a_qq, apparent_q_inductance, q_flux
from sensorless_speed.scenarios import paper_step
from sensorless_speed.simulate import simulate

#: The 2.2-kW IPM (config/foc_idle_load_step_ipm.yaml), its L_q at 70 % at 9 A.
IPM = MotorParams(
    R=3.6, L_d=0.036, L_q=0.051, lambda_m=0.545, n_p=3, j=0.015, f=0.0, tau_l=0.0,
    scaling="amplitude_invariant", saturation_current=9.0, saturation_ratio=0.7,
)  # fmt: skip


def test_the_flux_solves_the_model_and_its_slope_is_the_incremental_inductance():
    """psi_q(i_q) inverts i_q = (a_q0 + a_qq |psi|) psi to roundoff; d psi/d i (central
    differences) is the incremental inductance; the apparent one is 0.7 L_q at 9 A, L_q
    at 0, and falls monotonically."""
    aqq = a_qq(IPM)
    currents = np.linspace(-30.0, 30.0, 121)
    for i in currents:
        psi, inc = q_flux(float(i), IPM)
        assert (1.0 / IPM.Lq + aqq * abs(psi)) * psi == pytest.approx(i, abs=1e-12)
        h = 1e-5
        fd = (q_flux(float(i) + h, IPM)[0] - q_flux(float(i) - h, IPM)[0]) / (2 * h)
        assert inc == pytest.approx(fd, rel=1e-6)
    assert apparent_q_inductance(9.0, IPM) == pytest.approx(0.7 * IPM.Lq, rel=1e-12)
    assert apparent_q_inductance(-9.0, IPM) == pytest.approx(0.7 * IPM.Lq, rel=1e-12)
    assert apparent_q_inductance(0.0, IPM) == IPM.Lq
    apparent = [apparent_q_inductance(float(i), IPM) for i in np.linspace(0.1, 30.0, 50)]
    assert np.all(np.diff(apparent) < 0)


def test_a_motor_that_does_not_saturate_is_linear():
    m = replace(IPM, saturation_current=0.0)
    assert not m.saturates and a_qq(m) == 0.0
    assert q_flux(5.0, m) == (m.Lq * 5.0, m.Lq)


def test_a_ratio_outside_0_1_is_refused():
    with pytest.raises(ParameterError, match="saturation_ratio"):
        replace(IPM, saturation_ratio=1.3)


def test_the_saturated_motor_conserves_energy():
    """Table 1's motor under a 15-N m load (i_q about 12 A) with its q axis at 70 % at
    12 A, the paper's open-loop start and step: electrical input = copper loss + the
    change of the magnetic energy (int i d psi of the saturating axis) + int omega tau_e,
    the torque (L_d i_d + lambda_m) i_q - psi_q i_d. A torque or an energy that did not
    belong to the voltage equation's saturated flux would leave a residual: measured
    -2.7e-8 J of 4061 J, and -0.066 J with the linear motor's energy in its place."""
    motor = MotorParams(tau_l=15.0, saturation_current=12.0, saturation_ratio=0.7)
    sc = paper_step(step_time=1.0, duration=2.0)
    s = simulate(sc, motor, DriveParams(), sample_rate=20000.0)
    e = power_balance(s.t, s.i_ab_true, s.v_ab, s.omega, s.theta, motor)
    p_mech = np.trapezoid(s.omega * s.tau_e, s.t)
    assert e["input"] > 100.0
    assert e["input"] == pytest.approx(e["copper"] + e["magnetic"] + p_mech, rel=1e-5)
    # and it saturated: the q current reached the saturating range
    ang = motor.n_p * s.theta
    i_q = s.i_ab_true[:, 1] * np.cos(ang) - s.i_ab_true[:, 0] * np.sin(ang)
    assert np.max(np.abs(i_q)) > 10.0
    # with a linear motor's magnetic energy the same record does not balance
    lin = power_balance(
        s.t, s.i_ab_true, s.v_ab, s.omega, s.theta, replace(motor, saturation_current=0.0)
    )
    gap = e["input"] - (e["copper"] + e["magnetic"] + p_mech)
    gap_linear = lin["input"] - (lin["copper"] + lin["magnetic"] + p_mech)
    assert abs(gap) < 1e-9 * e["input"]
    assert abs(gap_linear) > 1e-5 * e["input"]
