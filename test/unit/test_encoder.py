"""The virtual encoder (sensorless_speed.encoder) against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sensorless_speed.encoder import VirtualEncoder, wrap


@pytest.mark.parametrize("n_p", [1, 3, 21])
def test_position_is_continuous_and_follows_the_rotor(n_p):
    """A rotor turning back and forth over many turns: the position from wrapped electrical
    angles equals the true mechanical angle up to the start's pole pitch."""
    t = np.arange(0, 2.0, 1e-4)
    theta = 3.0 * np.sin(2 * math.pi * 0.7 * t) + 40.0 * t  # mechanical [rad]
    omega = np.gradient(theta, t)
    enc = VirtualEncoder(n_p)
    pos = np.array(
        [
            enc.update(int(k * 1e5), float((n_p * th) % (2 * math.pi)), float(w))
            for k, (th, w) in enumerate(zip(theta, omega, strict=True))
        ]
    )
    offset = pos[0] - theta[0]
    # the offset is a whole number of pole pitches, fixed at the start
    assert abs(offset * n_p / (2 * math.pi) - round(offset * n_p / (2 * math.pi))) < 1e-9
    np.testing.assert_allclose(pos - offset, theta, atol=1e-9)


def test_angle_error_is_electrical_and_carried_to_the_truths_stamp():
    n_p = 4
    enc = VirtualEncoder(n_p)
    omega = 50.0  # rad/s mechanical
    bias = 0.2  # rad electrical
    for k in range(100):
        ns = k * 1_000_000
        th = omega * ns * 1e-9
        enc.update(ns, (n_p * th + bias) % (2 * math.pi), omega)
    # a truth 0.5 ms after the newest estimate, whole pole pitches away: only the bias
    ns = 99 * 1_000_000 + 500_000
    truth = omega * ns * 1e-9 + 2 * (2 * math.pi / n_p)
    e = enc.add_truth(ns, truth)
    assert e == pytest.approx(bias / n_p, abs=1e-9)
    assert enc.error_rms() == pytest.approx(bias / n_p, abs=1e-9)
    assert enc.add_truth(ns + 50_000_000, truth) is None  # too far from any estimate


def test_no_angle_no_position():
    enc = VirtualEncoder(3)
    assert enc.update(0, None, 10.0) is None
    assert enc.add_truth(0, 1.0) is None and enc.error_rms() is None


def test_wrap():
    for x in (-7.0, -math.pi, 0.0, 3.0, 10.0):
        w = wrap(x)
        assert -math.pi <= w < math.pi and math.isclose(math.cos(w), math.cos(x), abs_tol=1e-12)


def test_estimates_a_batch_apart_count_the_turns_between_them():
    """Estimates 0.1 s apart at 300 rad/s electrical (almost five turns between two):
    the speed supplies the turns, the angle the rest."""
    n_p = 3
    enc = VirtualEncoder(n_p)
    omega = 100.0
    for k in range(30):
        ns = k * 100_000_000
        th = omega * ns * 1e-9
        pos = enc.update(ns, (n_p * th) % (2 * math.pi), omega * (1 + 1e-3))  # 0.1 % off
    assert pos == pytest.approx(omega * 29 * 0.1, abs=1e-9)
