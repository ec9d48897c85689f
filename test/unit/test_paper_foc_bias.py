"""The README's claim on ``paper`` under FOC: it underestimates, by 9-42 % over the bias
map's grid (Table 1 motor, 10-40 rad/s, 0.2-2 N m), more with load and at low speed.

The fixed point is the least-squares solution of regression (33) on the simulated
samples, written out here from the currents and voltages (not the estimator's code);
test_excitation.py shows that the gradient law settles there.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from records import simulated
from sensorless_speed.motors import TABLE_1, TABLE_1_FOC
from sensorless_speed.scenarios import constant


def _bias(w: float, tau: float) -> float:
    sc = constant(
        duration=1.0,
        drive="foc",
        speed_times=(0.0,),
        speed_values=(w,),
        load_times=(0.0,),
        load_values=(tau,),
    )
    s = simulated(sc, replace(TABLE_1, tau_l=0.0), TABLE_1_FOC, sample_rate=4000.0)
    tail = s.t > 0.7
    i, v, m = s.i_ab[tail], s.v_ab[tail], TABLE_1
    a_i = np.hypot(i[:, 0], i[:, 1])
    a_v = np.hypot(v[:, 0], v[:, 1])
    S = i[:, 1] * v[:, 0] - i[:, 0] * v[:, 1]
    psi = S / a_i
    phi = m.n_p * (m.lambda_m * S / (a_i * a_v) - a_i * m.L)
    omega = float(np.mean(s.omega[tail]))
    return (float(np.sum(phi * psi) / np.sum(phi * phi)) - omega) / omega


@pytest.fixture(scope="module")
def corners():
    return {(w, tau): _bias(w, tau) for w in (10.0, 40.0) for tau in (0.2, 2.0)}


def test_paper_underestimates_under_foc_by_9_to_42_percent(corners):
    for key, b in corners.items():
        assert -0.43 < b < -0.085, key  # an underestimate, of the quoted size


def test_paper_bias_grows_with_load_and_at_low_speed(corners):
    for w in (10.0, 40.0):
        assert corners[(w, 2.0)] < corners[(w, 0.2)] - 0.1  # more load: more bias
    for tau in (0.2, 2.0):
        assert corners[(10.0, tau)] < corners[(40.0, tau)]  # lower speed: more bias
