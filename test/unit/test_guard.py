"""The encoder guard (guard.py) on synthetic records whose faults are known.

A rotor turning at a known speed profile; an encoder of 4096 counts a revolution at
1 kHz; an estimate at 4 kHz whose electrical angle is n_p times the rotor's plus a
constant offset (pole pitch and delay) and white noise, its speed with noise. Each
fault is injected at T_FAULT; the expectations come from the injection: its class,
and a detection within the time the residual takes to cross the limit plus two
encoder samples. Healthy records (steady, ramps through zero, idle with an estimate
that is noise) over ten seeds raise nothing.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from sensorless_speed.guard import EncoderGuard, GuardConfig

N_P = 3
COUNTS = 4096
ENC_RATE, EST_RATE = 1000.0, 4000.0
T_FAULT, T_END = 1.0, 2.0
OFFSET = 1.0  # rad electrical: the estimate's start pole pitch and delay


def _omega(t, profile):
    if profile == "steady":
        return np.full_like(t, 50.0)
    if profile == "ramp":  # 40 rad/s through zero and back: the angle is not judged near 0
        return 40.0 * np.cos(2 * np.pi * 0.5 * t)
    if profile == "idle":
        return np.zeros_like(t)
    raise ValueError(profile)


def _theta(t, profile):
    dt = 1e-5
    grid = np.arange(0.0, T_END + 2 * dt, dt)
    th = np.concatenate(([0.0], np.cumsum(_omega(grid, profile)[:-1] * dt)))
    return np.interp(t, grid, th)


def _run(profile="steady", fault=None, seed=0, noise=0.02):
    rng = np.random.default_rng(seed)
    cfg = GuardConfig(n_p=N_P)
    g = EncoderGuard(cfg)
    t_est = np.arange(0.0, T_END, 1 / EST_RATE)
    t_enc = np.arange(0.0, T_END, 1 / ENC_RATE)
    w_est = _omega(t_est, profile) + rng.normal(0, 0.05, t_est.shape)
    # at idle the estimate's angle is noise: no back-EMF
    sigma = np.where(np.abs(_omega(t_est, profile)) * N_P < 5.0, 1.5, noise)
    phi = N_P * _theta(t_est, profile) + OFFSET + rng.normal(0, 1, t_est.shape) * sigma
    q = 2 * np.pi / COUNTS
    enc = np.floor(_theta(t_enc, profile) / q) * q
    after = t_enc >= T_FAULT
    th_f = float(np.interp(T_FAULT, t_enc, enc))
    if fault == "stuck":
        enc[after] = th_f
    elif fault == "jump":
        enc[after] += 0.5
    elif fault == "noise":
        enc[after] += rng.normal(0, 0.3, int(after.sum()))
    elif fault == "flip":
        enc[after] = 2 * th_f - enc[after]
    elif fault == "scale":
        enc[after] = th_f + 2.0 * (enc[after] - th_f)
    elif fault == "slip":  # 16 counts lost every 20 ms
        lost = np.floor((t_enc - T_FAULT) / 0.02 + 1) * 16 * q
        enc[after] -= lost[after]
    elif fault == "disconnect":
        enc[after] = np.nan
    events = [(t, 0, k) for k, t in enumerate(t_est)] + [(t, 1, k) for k, t in enumerate(t_enc)]
    events.sort()
    log = []
    for t, kind, k in events:
        if kind == 0:
            g.estimate(t, float(phi[k]), float(w_est[k]))
            g.check(t)
        elif not (fault == "dropout" and t >= T_FAULT):
            g.encoder(t, float(enc[k]))
        log.append((t, g.source, g.fault, g.position))
    return g, log


def _first_fault(log):
    return next(((t, f) for t, _, f, _ in log if f), (None, ""))


@pytest.mark.parametrize("profile", ["steady", "ramp", "idle"])
@pytest.mark.parametrize("seed", range(10))
def test_no_false_alarm_on_healthy_records(profile, seed):
    g, log = _run(profile, seed=seed)
    assert _first_fault(log) == (None, ""), (profile, seed)
    assert g.switches == 0 and g.source == "encoder"


def _crossing_time(rate_e: float) -> float:
    """When a residual growing at rate_e [rad/s electrical] crosses the smallest limit."""
    return GuardConfig(n_p=N_P).angle_limit / rate_e


#: fault -> (class expected, when the residual crosses the limit after T_FAULT [s])
EXPECTED = {
    "stuck": ("stuck", _crossing_time(N_P * 50.0)),
    "jump": ("jump", 0.0),
    "noise": ("noise", 0.0),
    "flip": ("flip", _crossing_time(2 * N_P * 50.0)),
    "scale": ("scale", _crossing_time(N_P * 50.0)),
    # 16 counts a 20 ms: 0.0737 rad electrical a step, the limit after 5 steps (80 ms)
    "slip": ("slip", 0.08),
    # from the last sample before the fault, one encoder period before it
    "dropout": ("dropout", GuardConfig(n_p=N_P).timeout - 1 / ENC_RATE),
    "disconnect": ("disconnect", GuardConfig(n_p=N_P).timeout),
}


@pytest.mark.parametrize("fault", list(EXPECTED))
def test_each_fault_is_classified_and_detected_in_time(fault):
    cls, crossing = EXPECTED[fault]
    g, log = _run("steady", fault=fault)
    t, _ = _first_fault(log)
    # the class as the fault goes on (a noise burst's first sample looks like a jump)
    assert g.fault == cls, (fault, g.fault)
    late = t - (T_FAULT + crossing)
    assert -1e-9 <= late <= 2 / ENC_RATE + 1 / EST_RATE, (fault, late)
    assert g.source == "estimate" and g.switches == 1


@pytest.mark.parametrize("fault", ["stuck", "jump", "flip", "dropout"])
def test_the_switch_carries_on_from_the_last_agreed_state(fault):
    """Against the rotor: the published position's error after the switch equals its
    error at the last sample both agreed on (the estimate's motion since is added to
    the encoder's position then), within the estimate's noise, and stays so."""
    _, log = _run("steady", fault=fault)
    t = np.array([x[0] for x in log])
    pos = np.array([x[3] for x in log])
    err = pos - _theta(t, "steady")
    k = next(i for i, x in enumerate(log) if x[1] == "estimate")
    good = (t < T_FAULT) & (t > T_FAULT - 0.01)  # the encoder's error before the fault
    before = float(np.median(err[good]))
    after = err[k:]
    # quantisation (1.5 mrad) and the estimate's noise (0.02 / 3 rad mechanical)
    assert np.abs(after - before).max() < 0.05, np.abs(after - before).max()


def test_a_converging_estimate_raises_nothing_until_it_agrees():
    """At start-up the estimate's angle wanders (a PLL acquiring lock); the guard learns
    the offset afresh until both agree for `hold`, and raises no fault meanwhile."""
    g = EncoderGuard(GuardConfig(n_p=N_P))
    w = 50.0
    for k in range(1500):
        t = k / ENC_RATE
        wander = 2.0 * math.exp(-t / 0.1) * math.sin(40 * t)  # rad electrical, dies out
        g.estimate(t, N_P * w * t + OFFSET + wander, w)
        g.encoder(t, w * t)
        assert g.fault == "", t
    assert g.armed


def test_fail_back_after_hold_once_the_encoder_is_healthy_again():
    cfg = GuardConfig(n_p=N_P)
    g = EncoderGuard(cfg)
    rng = np.random.default_rng(3)
    w = 50.0
    t_est = np.arange(0.0, 3.0, 1 / EST_RATE)
    t_enc = np.arange(0.0, 3.0, 1 / ENC_RATE)
    events = sorted([(t, 0) for t in t_est] + [(t, 1) for t in t_enc])
    back = None
    err = []  # the published position against the rotor's, with the source
    for t, kind in events:
        if kind == 0:
            g.estimate(t, N_P * w * t + OFFSET + rng.normal(0, 0.02), w)
            g.check(t)
        elif not 1.0 <= t < 1.2:  # 0.2 s without encoder
            g.encoder(t, w * t)
        if back is None and g.switches == 2:
            back = t
        err.append((g.source, g.position_at(t) - w * t))
    assert g.source == "encoder" and g.fault == "" and g.switches == 2
    # no step at the fail-back: the estimate's position (carried on from the last agreed
    # state) and the encoder's agree within the estimate's noise there
    k = next(
        i
        for i in range(1, len(err))
        if err[i][0] == "encoder" and err[i - 1][0] != "encoder" and i > 10
    )
    assert abs(err[k][1] - err[k - 1][1]) < 0.05
    # healthy again from 1.2 s: back after `hold`
    assert 1.2 + cfg.hold <= back <= 1.2 + cfg.hold + 2 / ENC_RATE


def test_speed_residual_from_the_encoders_velocity():
    g = EncoderGuard(GuardConfig(n_p=N_P))
    for k in range(1000):  # armed after `hold` (0.5 s) of agreement
        t = k / ENC_RATE
        g.estimate(t, N_P * 50.0 * t + OFFSET, 50.0)
        g.encoder(t, 50.0 * t, velocity=50.0 if k < 700 else 60.0)
    assert g.armed and g.fault == "speed" and g.speed_residual == pytest.approx(0.2)
    assert math.isclose(g.velocity, 50.0)  # the estimate's, published
