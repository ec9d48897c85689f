"""The encoder guard on the suite's FOC scenarios: the virtual encoder (flux_pll given
the true model, published once a batch of 20 samples as the live node does) against the
simulated encoder (encoder_model: 4096 counts, 1 kHz). Healthy runs of every scenario
(idle, load and speed steps, ramps through zero, the robot motor at 20 kHz) at two
seeds raise nothing; a stuck encoder in the middle of a steady window is found."""

from __future__ import annotations

import pytest
from records import foc_record
from sensorless_speed.encoder_model import EncoderModel, SimulatedEncoder
from sensorless_speed.estimators import make_estimator
from sensorless_speed.guard import EncoderGuard, GuardConfig
from sensorless_speed.params import EstimatorParams

BATCH = 20
SCENARIOS = ["foc_idle_load_step_ipm", "foc_ramps_ipm", "foc_robot_joint", "foc_idle_load_step"]


def _guarded(config: str, seed: int, fault: str = "none", fault_at: float = 0.0):
    s, est_motor, plant, *_ = foc_record(config, seed=seed)
    b = make_estimator(est_motor, EstimatorParams(method="flux_pll")).update(s.t, s.i_ab, s.v_ab)
    enc = SimulatedEncoder(EncoderModel(rate=1000.0, fault=fault, fault_at=fault_at))
    readings = enc.readings(s.t, s.theta)
    g = EncoderGuard(GuardConfig(n_p=plant.n_p))
    events = [(s.t[k], 0, k) for k in range(BATCH - 1, len(s.t), BATCH)]
    events += [(r[0], 1, j) for j, r in enumerate(readings)]
    events.sort()
    first = None
    for t, kind, k in events:
        if kind == 0:
            g.estimate(t, float(b.angle[k]), float(b.omega_hat[k]))
            g.check(t)
        else:
            g.encoder(*readings[k][:2])
        if first is None and g.fault:
            first = (t, g.fault)
    return g, first, s


@pytest.mark.parametrize("config", SCENARIOS)
@pytest.mark.parametrize("seed", [0, 7])
def test_no_false_alarm_on_the_foc_scenarios(config, seed):
    g, first, _ = _guarded(config, seed)
    assert first is None, (config, seed, first, g.angle_residual, g.angle_limit)
    assert g.armed  # the estimate did become a second opinion


def test_a_stuck_encoder_is_found_on_the_ipm_at_speed():
    # 2.5 s: after the speed step to 125.7 rad/s (377 rad/s electrical), steady
    _, first, _ = _guarded("foc_idle_load_step_ipm", 0, fault="stuck", fault_at=2.5)
    assert first is not None and first[1] == "stuck", first
    # the residual crosses 0.35 rad within 1 ms at 377 rad/s; the estimate comes every
    # 5 ms and is judged once an encoder reading after it is in (1 ms)
    assert 2.5 <= first[0] <= 2.5 + 0.001 + 0.005 + 0.001, first
