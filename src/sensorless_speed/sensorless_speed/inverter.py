"""The converter and the measurement chain of a drive.

Voltage: the controller's alpha-beta reference becomes phase references with
min-max zero-sequence injection (equivalent to space-vector modulation: the
linear range reaches |u| = u_dc / sqrt(3)), then duty cycles
d_x = 1/2 + u_x / u_dc. Two converter models:

- ``zoh``: the mean voltage of the period, held constant over it;
- ``pwm``: carrier comparison with a symmetric triangle that peaks at the
  period start, so each phase is high on [(1 - d) T_s / 2, (1 + d) T_s / 2]
  and the current sampled at the period start (the carrier peak, mid zero
  vector) equals the period-average current up to the ripple.

Dead time t_d shifts each phase's mean voltage by -sign(i_x) u_dc t_d / T_s
(the free-wheeling diode conducts during the blanking interval), applied as a
duty-cycle change. Phase currents are measured on phases a and b (c = -a - b,
as a two-sensor drive does), with optional white noise and ADC quantisation.
"""

from __future__ import annotations

import math

from .frames import SQRT3


def duty_cycles(u1: float, u2: float, u_dc: float) -> tuple[float, float, float]:
    """Duty cycles (a, b, c) in [0, 1] of an alpha-beta voltage reference [V]."""
    half_b = 0.5 * SQRT3 * u2
    ua = u1
    ub = -0.5 * u1 + half_b
    uc = -0.5 * u1 - half_b
    u0 = -0.5 * (max(ua, ub, uc) + min(ua, ub, uc))
    return tuple(min(max(0.5 + (u + u0) / u_dc, 0.0), 1.0) for u in (ua, ub, uc))


def with_dead_time(
    duties: tuple[float, float, float], i1: float, i2: float, dead_time: float, Ts: float
) -> tuple[float, float, float]:
    """Duty cycles after the dead-time error, given the alpha-beta current [A]."""
    if dead_time == 0:
        return duties
    half_b = 0.5 * SQRT3 * i2
    currents = (i1, -0.5 * i1 + half_b, -0.5 * i1 - half_b)
    loss = dead_time / Ts
    return tuple(
        min(max(d - math.copysign(loss, i) if i != 0 else d, 0.0), 1.0)
        for d, i in zip(duties, currents)
    )


def leg_to_ab(la: float, lb: float, lc: float) -> tuple[float, float]:
    """Alpha-beta voltage [V] of leg voltages (zero sequence drops out)."""
    return (2.0 * la - lb - lc) / 3.0, (lb - lc) / SQRT3


def mean_voltage(duties: tuple[float, float, float], u_dc: float) -> tuple[float, float]:
    """The period-mean alpha-beta voltage [V] of duty cycles (the ZOH converter)."""
    return leg_to_ab(*(u_dc * (d - 0.5) for d in duties))


def pwm_segments(
    duties: tuple[float, float, float], u_dc: float, Ts: float
) -> list[tuple[float, float, float]]:
    """Switching segments of one carrier period: a list of (duration [s], u1, u2 [V])."""
    edges = [0.0, Ts]
    for d in duties:
        edges += [0.5 * (1.0 - d) * Ts, 0.5 * (1.0 + d) * Ts]
    edges.sort()
    out = []
    for t0, t1 in zip(edges[:-1], edges[1:]):
        if t1 - t0 <= 0.0:
            continue
        mid = 0.5 * (t0 + t1) / Ts
        legs = [0.5 * u_dc if abs(mid - 0.5) < 0.5 * d else -0.5 * u_dc for d in duties]
        out.append((t1 - t0, *leg_to_ab(*legs)))
    return out


def measure_current(
    i1: float,
    i2: float,
    noise_a: float,
    noise_b: float,
    lsb: float,
    offset_a: float = 0.0,
    offset_b: float = 0.0,
    gain_b: float = 1.0,
) -> tuple[float, float]:
    """Sampled alpha-beta current [A] as two phase sensors and an ADC see it.

    Phase b is scaled by ``gain_b`` (sensor gain mismatch), each phase gets its
    sensor offset and noise value [A], and both are rounded to the ADC step
    ``lsb`` [A] (0: no quantisation); c = -(a + b) as a two-sensor drive
    assumes. An offset puts a standing (DC) vector on the alpha-beta current, a
    gain mismatch a negative-sequence component of (gain_b - 1)/2 of the
    amplitude (both rotate the wrong way or not at all).
    """
    a = i1 + offset_a + noise_a
    b = gain_b * (-0.5 * i1 + 0.5 * SQRT3 * i2) + offset_b + noise_b
    if lsb > 0:
        a = round(a / lsb) * lsb
        b = round(b / lsb) * lsb
    return a, (a + 2.0 * b) / SQRT3
