"""A rotor encoder as a drive has one, and the ways it fails: what motor_sim publishes on
``encoder/joint_state`` (the truth stays on ``motor/joint_state``).

An incremental encoder of ``counts`` a mechanical revolution read at ``rate`` Hz:
the position is the rotor's angle floored to a count, ``latency`` seconds old, and the
velocity the counts' difference over the last read period. From ``fault_at`` seconds
of simulation time on, one fault (``fault``):

- ``stuck``: the reading freezes;
- ``dropout``: no more readings;
- ``jump``: the count jumps by ``counts / 8`` (45 degrees mechanical) once;
- ``noise``: each reading off by a normal number of counts, ``counts / 64`` RMS;
- ``slip``: ``counts / 256`` counts lost every 20 ms (a dirty disc, a noisy line);
- ``flip``: the direction reverses (A and B swapped);
- ``scale``: twice the counts a revolution (a wrong ``counts`` setting);
- ``disconnect``: readings go on without a position (NaN).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FAULTS = ("none", "stuck", "dropout", "jump", "noise", "slip", "flip", "scale", "disconnect")


@dataclass(frozen=True, kw_only=True)
class EncoderModel:
    """Settings of the simulated encoder (module docstring).

    Attributes
    ----------
    counts : int
        Counts a mechanical revolution.
    rate : float
        Readings a second [Hz]; 0: no encoder.
    latency : float
        Age of a reading when it is stamped [s].
    fault : str
        One of :data:`FAULTS`.
    fault_at : float
        Simulation time the fault starts [s].
    seed : int
        Seed of the noise fault.
    """

    counts: int = 4096
    rate: float = 0.0
    latency: float = 0.0
    fault: str = "none"
    fault_at: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        from .params import ParameterError

        if self.fault not in FAULTS:
            raise ParameterError(
                f"encoder.fault must be one of {', '.join(FAULTS)}, got {self.fault!r}"
            )
        if not (isinstance(self.counts, int) and self.counts >= 4):
            raise ParameterError(f"encoder.counts must be an integer >= 4, got {self.counts!r}")
        for name in ("rate", "latency", "fault_at"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ParameterError(f"encoder.{name} must be a finite number >= 0, got {v!r}")


class SimulatedEncoder:
    """Readings of an :class:`EncoderModel` from the simulated rotor."""

    def __init__(self, model: EncoderModel):
        self.model = model
        self._next = 0  # index of the next reading (time next / rate)
        self._rng = np.random.default_rng(model.seed)
        self._frozen: float | None = None
        self._at_fault: float | None = None  # true counts at the fault (flip, scale)
        self._last: float | None = None  # the last reading's position [rad]

    def readings(self, t: np.ndarray, theta: np.ndarray) -> list[tuple[float, float, float]]:
        """(stamp [s], position [rad], velocity [rad/s]) of the readings due within the
        rotor's samples ``t`` [s], ``theta`` [rad mech] (increasing times)."""
        m = self.model
        if m.rate <= 0.0 or t.shape[0] == 0:
            return []
        q = 2.0 * math.pi / m.counts
        out = []
        while True:
            t_read = self._next / m.rate
            if t_read - m.latency > t[-1]:
                break
            self._next += 1
            t_meas = t_read - m.latency
            if t_meas < t[0] - 1e-12 and self._next > 1:
                continue
            true_counts = math.floor(float(np.interp(t_meas, t, theta)) / q)
            counts = self._faulted(t_read, true_counts)
            if counts is None:
                continue  # dropout
            pos = counts * q if math.isfinite(counts) else math.nan
            vel = math.nan
            if self._last is not None and math.isfinite(pos) and math.isfinite(self._last):
                vel = (pos - self._last) * m.rate
            self._last = pos
            out.append((t_read, pos, vel))
        return out

    def _faulted(self, t: float, c: int) -> float | None:
        m = self.model
        if m.fault == "none" or t < m.fault_at:
            return float(c)
        if self._at_fault is None:
            self._at_fault = c
        c0 = self._at_fault
        if m.fault == "stuck":
            return float(c0)
        if m.fault == "dropout":
            return None
        if m.fault == "jump":
            return float(c + m.counts // 8)
        if m.fault == "noise":
            return float(c + round(self._rng.normal(0.0, m.counts / 64)))
        if m.fault == "slip":
            steps = math.floor((t - m.fault_at) / 0.02) + 1
            return float(c - steps * (m.counts // 256))
        if m.fault == "flip":
            return float(2 * c0 - c)
        if m.fault == "scale":
            return float(c0 + 2 * (c - c0))
        return math.nan  # disconnect
