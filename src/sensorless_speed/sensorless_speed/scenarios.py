"""Operating scenarios: set-points A0(t), xi0(t), load tau_l(t) and measurement noise.

The paper's section 4 defines three experiments, all with the drive amplitude
A0 = 60 V (``DriveParams.A0``); ``constant`` adds any fixed frequency, which
with a matched amplitude A0 ~ lambda_m xi0 gives the operating point where the
paper's simplification holds.

==============  =====================================================  ====
name            set-points                                             k
==============  =====================================================  ====
paper_step      xi0 = 60 rad/s -> 66 rad/s at t = 200 s                20
paper_sine      xi0 = 60 + 0.06 sin(0.2 t) for t >= 50 s               50
paper_noise     xi0 = 20 rad/s, current noise W(s) w(t), N = 0.1       5
constant        xi0 given (A0 from the drive)                          20
==============  =====================================================  ====
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

from .params import ParameterError, _coerce


@dataclass(frozen=True)
class Scenario:
    """Set-points and disturbances of one experiment.

    Attributes
    ----------
    name : str
        Scenario name.
    duration : float
        Length of the run [s]; 0 means endless (live simulation only).
    xi0 : float
        Electrical frequency set-point before any change [rad/s].
    step_time, step_xi0 : float
        At ``step_time`` [s] the frequency set-point steps to ``step_xi0``
        [rad/s]; ``step_time`` < 0 disables the step.
    sine_start, sine_amplitude, sine_omega : float
        From ``sine_start`` [s] on, ``sine_amplitude`` sin(``sine_omega`` t)
        [rad/s, rad/s] is added to xi0 (eq. (42)-(43)); amplitude 0 disables it.
    load_step_time, load_step_tau : float
        At ``load_step_time`` [s] the load torque becomes ``load_step_tau``
        [N m]; a negative time disables it.
    ramp_start, ramp_stop, ramp_rate : float
        Between ``ramp_start`` and ``ramp_stop`` [s] the frequency set-point
        rises by ``ramp_rate`` [rad/s^2] (and keeps the reached value after).
    noise_power : float
        Power N of the band-limited white noise driving W(s) on the measured
        current; 0 disables noise.
    gain : float
        The estimator gain k the paper uses with this scenario.
    """

    name: str = "constant"
    duration: float = 60.0
    xi0: float = 60.0
    step_time: float = -1.0
    step_xi0: float = 0.0
    sine_start: float = 0.0
    sine_amplitude: float = 0.0
    sine_omega: float = 0.0
    load_step_time: float = -1.0
    load_step_tau: float = 0.0
    ramp_start: float = 0.0
    ramp_stop: float = 0.0
    ramp_rate: float = 0.0
    noise_power: float = 0.0
    gain: float = 20.0

    def __post_init__(self) -> None:
        for key in ("duration", "noise_power"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0):
                raise ParameterError(f"scenario.{key} must be non-negative, got {value!r}")
        if not (math.isfinite(self.gain) and self.gain > 0):
            raise ParameterError(f"scenario.gain must be positive, got {self.gain!r}")

    def xi0_at(self, t: float) -> float:
        """Electrical frequency set-point xi0(t) [rad/s]."""
        xi0 = self.xi0
        if 0.0 <= self.step_time <= t:
            xi0 = self.step_xi0
        if self.sine_amplitude != 0.0 and t >= self.sine_start:
            xi0 += self.sine_amplitude * math.sin(self.sine_omega * t)
        if self.ramp_rate != 0.0 and t > self.ramp_start:
            xi0 += self.ramp_rate * (min(t, self.ramp_stop) - self.ramp_start)
        return xi0

    def tau_l_at(self, t: float, tau_l: float) -> float:
        """Load torque at time t [N m], given the motor's constant load tau_l."""
        if 0.0 <= self.load_step_time <= t:
            return self.load_step_tau
        return tau_l

    def change_times(self) -> list[float]:
        """Times at which a set-point or the load changes, starting with 0."""
        times = [0.0]
        if self.step_time > 0:
            times.append(self.step_time)
        if self.sine_amplitude != 0.0 and self.sine_start > 0:
            times.append(self.sine_start)
        if self.load_step_time > 0:
            times.append(self.load_step_time)
        if self.ramp_rate != 0.0:
            times += [t for t in (self.ramp_start, self.ramp_stop) if t > 0]
        return sorted(set(times))

    def synchronous_speed(self, n_p: int, t: float) -> float:
        """Mechanical speed the rotor follows in steady state, xi0(t)/n_p [rad/s]."""
        return self.xi0_at(t) / n_p


def paper_step(**overrides: Any) -> Scenario:
    """Scenario 1 of the paper: frequency step 60 -> 66 rad/s at 200 s, k = 20 (41)."""
    return replace(
        Scenario(
            name="paper_step", duration=260.0, xi0=60.0, step_time=200.0, step_xi0=66.0, gain=20.0
        ),
        **overrides,
    )


def paper_sine(**overrides: Any) -> Scenario:
    """Scenario 2: xi0 = 60 + 0.06 sin(0.2 t) from 50 s on, k = 50 (42)-(43)."""
    return replace(
        Scenario(
            name="paper_sine",
            duration=150.0,
            xi0=60.0,
            sine_start=50.0,
            sine_amplitude=0.06,
            sine_omega=0.2,
            gain=50.0,
        ),
        **overrides,
    )


def paper_noise(**overrides: Any) -> Scenario:
    """Scenario 3: xi0 = 20 rad/s, current noise of power N = 0.1 through W(s), k = 5 (44)."""
    return replace(
        Scenario(name="paper_noise", duration=100.0, xi0=20.0, noise_power=0.1, gain=5.0),
        **overrides,
    )


def constant(**overrides: Any) -> Scenario:
    """A fixed frequency set-point (default xi0 = 60 rad/s for 60 s)."""
    return replace(Scenario(name="constant"), **overrides)


SCENARIOS = {
    "paper_step": paper_step,
    "paper_sine": paper_sine,
    "paper_noise": paper_noise,
    "constant": constant,
}

PAPER_SCENARIOS = ("paper_step", "paper_sine", "paper_noise")


def make_scenario(name: str, **overrides: Any) -> Scenario:
    """Scenario by name with field overrides; unknown names raise ParameterError."""
    if name not in SCENARIOS:
        raise ParameterError(f"scenario.name must be one of {', '.join(SCENARIOS)}, got {name!r}")
    return SCENARIOS[name](**overrides)


def scenario_from_mapping(data: Mapping[str, Any] | None) -> Scenario:
    """Scenario from a params-file section ``scenario: {name: ..., duration: ...}``."""
    values = _coerce(Scenario, "scenario", data)
    name = values.pop("name", "constant")
    return make_scenario(name, **values)
