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

Field-oriented-control scenarios (``drive.mode`` foc; defaults for the Table 1
motor, params files in config/ give them for other motors too): a speed
reference and a load torque as piecewise-linear profiles (a repeated time is a
step).

==================  ===========================================================
foc_idle_load_step  speed step to 20 rad/s at 0 s, idle (friction only), load
                    step to 1 N m at 1 s, speed step to 30 rad/s at 2 s; 3.5 s
foc_reversal        20 rad/s, ramp through zero to -20 rad/s from 1 s to 2 s,
                    constant load 0.2 N m; 3 s
foc_ramp_load       5 rad/s, ramp to 30 rad/s from 0.5 s to 2.5 s while the load
                    ramps from 0 to 1 N m; 3.5 s
foc_dynamometer     the speed imposed by a load machine (20 rad/s), torque
                    control: current magnitude on MTPA 0 -> 2 A at 0.5 s; 1.5 s
==================  ===========================================================
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

from .params import ParameterError, _coerce


def profile_at(times: tuple[float, ...], values: tuple[float, ...], t: float) -> float:
    """Piecewise-linear profile at t: held before the first and after the last point.

    A repeated time is a step (the value after the step holds from that time on).
    """
    if t < times[0]:
        return values[0]
    # index of the last point with time <= t
    lo, hi = 0, len(times)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if times[mid] <= t:
            lo = mid
        else:
            hi = mid
    if lo == len(times) - 1:
        return values[lo]
    t0, t1 = times[lo], times[lo + 1]
    return values[lo] + (values[lo + 1] - values[lo]) * (t - t0) / (t1 - t0)


def profile_slope(times: tuple[float, ...], values: tuple[float, ...], t: float) -> float:
    """Slope of :func:`profile_at` at t (per second); 0 outside the profile and at steps."""
    for k in range(len(times) - 1):
        t0, t1 = times[k], times[k + 1]
        if t0 <= t < t1:
            return (values[k + 1] - values[k]) / (t1 - t0)
    return 0.0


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
    drive : str
        The drive the scenario is written for: ``open_loop`` or ``foc``
        (``drive.mode`` auto picks it).
    speed_times, speed_values : tuple of float
        Speed reference of the FOC drive, a piecewise-linear profile [s],
        [rad/s mechanical]; a repeated time is a step.
    load_times, load_values : tuple of float
        Load torque profile [s], [N m]; when given it replaces ``motor.tau_l``.
    current_times, current_values : tuple of float
        Torque control: the stator current magnitude |i| [A] on the MTPA curve, a
        profile [s], [A] (a repeated time is a step); when given it replaces the
        speed loop (the drive follows this current, not the speed reference).
    dynamometer : bool
        The rotor's speed is imposed by a load machine: it follows
        ``speed_times/speed_values`` exactly, whatever the torque (a test bench
        whose dynamometer holds the speed); no steps in that profile then.
    winding_rise_times, winding_rise_values, magnet_rise_times, magnet_rise_values
        A warming motor: the winding's and the magnets' temperature rise above the one
        the motor's parameters hold at, profiles [s], [K]; R and lambda_m follow
        (:mod:`sensorless_speed.thermal`); none: the motor as its parameters say.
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
    drive: str = "open_loop"
    speed_times: tuple = ()
    speed_values: tuple = ()
    load_times: tuple = ()
    load_values: tuple = ()
    current_times: tuple = ()
    current_values: tuple = ()
    dynamometer: bool = False
    winding_rise_times: tuple = ()
    winding_rise_values: tuple = ()
    magnet_rise_times: tuple = ()
    magnet_rise_values: tuple = ()

    def __post_init__(self) -> None:
        if self.drive not in ("open_loop", "foc"):
            raise ParameterError(f"scenario.drive must be open_loop or foc, got {self.drive!r}")
        for kind in ("speed", "load", "current", "winding_rise", "magnet_rise"):
            times = tuple(float(x) for x in getattr(self, f"{kind}_times"))
            values = tuple(float(x) for x in getattr(self, f"{kind}_values"))
            object.__setattr__(self, f"{kind}_times", times)
            object.__setattr__(self, f"{kind}_values", values)
            if len(times) != len(values):
                raise ParameterError(
                    f"scenario.{kind}_times and scenario.{kind}_values must have the same "
                    f"length, got {len(times)} and {len(values)}"
                )
            if not all(math.isfinite(x) for x in times + values):
                raise ParameterError(f"scenario.{kind}_times/values must be finite numbers")
            if any(b < a for a, b in zip(times, times[1:])):
                raise ParameterError(f"scenario.{kind}_times must not decrease, got {times}")
        if self.drive == "foc" and not self.speed_times:
            raise ParameterError("scenario.speed_times/speed_values: a FOC scenario needs them")
        if any(v < 0.0 for v in self.current_values):
            raise ParameterError(
                "scenario.current_values are current magnitudes [A], >= 0, got "
                f"{self.current_values}"
            )
        if self.dynamometer and any(b == a for a, b in zip(self.speed_times, self.speed_times[1:])):
            raise ParameterError(
                "scenario.dynamometer: the imposed speed profile cannot step (a repeated time in "
                f"scenario.speed_times {self.speed_times}); give the ramp a duration"
            )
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
        if self.load_times:
            return profile_at(self.load_times, self.load_values, t)
        if 0.0 <= self.load_step_time <= t:
            return self.load_step_tau
        return tau_l

    def speed_ref_at(self, t: float) -> float:
        """Speed reference of the FOC drive at time t [rad/s, mechanical]."""
        return profile_at(self.speed_times, self.speed_values, t)

    def current_at(self, t: float) -> float | None:
        """Stator current magnitude |i| [A] of a torque-controlled drive at time t; None:
        the speed loop sets the current."""
        if not self.current_times:
            return None
        return profile_at(self.current_times, self.current_values, t)

    def imposed_acceleration(self, t: float) -> float:
        """d omega / dt [rad/s^2] the dynamometer imposes at time t (``dynamometer``)."""
        return profile_slope(self.speed_times, self.speed_values, t)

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
        profiles = self.speed_times + self.load_times + self.current_times
        times += [t for t in profiles if 0 < t < self.duration]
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


def foc_idle_load_step(**overrides: Any) -> Scenario:
    """FOC: speed step, idle at almost zero current, load step at 1 s, speed step at 2 s."""
    return replace(
        Scenario(
            name="foc_idle_load_step",
            duration=3.5,
            drive="foc",
            speed_times=(0.0, 2.0, 2.0),
            speed_values=(20.0, 20.0, 30.0),
            load_times=(0.0, 1.0, 1.0),
            load_values=(0.0, 0.0, 1.0),
        ),
        **overrides,
    )


def random_steps(
    seed: int,
    duration: float = 5.0,
    speeds: tuple[float, float] = (50.0, 140.0),
    loads: tuple[float, float] = (0.0, 10.0),
    speed_steps: int = 3,
    load_steps: int = 2,
) -> Scenario:
    """FOC: speed-reference and load steps at random times (a drive's ordinary operation).

    ``speed_steps`` reference steps and ``load_steps`` load steps, each at a
    time uniform over [0.5 s, duration - 0.5 s] (independently: they may fall
    close together, as a user's do); the speeds [rad/s] uniform over
    ``speeds``, the loads [N m] over ``loads``, starting unloaded. The same
    ``seed`` gives the same scenario (numpy's default generator at 100 + seed).
    """
    import numpy as np

    rng = np.random.default_rng(100 + seed)

    def steps(times: np.ndarray, values: np.ndarray) -> tuple[tuple, tuple]:
        ts, vs = [0.0], [float(values[0])]
        for t, v0, v1 in zip(times, values[:-1], values[1:]):
            ts += [float(t), float(t)]
            vs += [float(v0), float(v1)]
        return tuple(ts), tuple(vs)

    at = np.sort(rng.uniform(0.5, duration - 0.5, speed_steps))
    speed_times, speed_values = steps(at, rng.uniform(*speeds, speed_steps + 1))
    at = np.sort(rng.uniform(0.5, duration - 0.5, load_steps))
    load_values = rng.uniform(*loads, load_steps + 1)
    load_values[0] = 0.0
    load_times, load_values = steps(at, load_values)
    return foc_idle_load_step(
        duration=duration,
        speed_times=speed_times,
        speed_values=speed_values,
        load_times=load_times,
        load_values=load_values,
    )


def foc_reversal(**overrides: Any) -> Scenario:
    """FOC: speed reversal through zero (20 -> -20 rad/s from 1 s to 2 s) under light load."""
    return replace(
        Scenario(
            name="foc_reversal",
            duration=3.0,
            drive="foc",
            speed_times=(0.0, 1.0, 2.0),
            speed_values=(20.0, 20.0, -20.0),
            load_times=(0.0,),
            load_values=(0.2,),
        ),
        **overrides,
    )


def foc_ramp_load(**overrides: Any) -> Scenario:
    """FOC: speed ramp 5 -> 30 rad/s from 0.5 s to 2.5 s under a load ramp 0 -> 1 N m."""
    return replace(
        Scenario(
            name="foc_ramp_load",
            duration=3.5,
            drive="foc",
            speed_times=(0.0, 0.5, 2.5),
            speed_values=(5.0, 5.0, 30.0),
            load_times=(0.0, 0.5, 2.5),
            load_values=(0.0, 0.0, 1.0),
        ),
        **overrides,
    )


def foc_dynamometer(**overrides: Any) -> Scenario:
    """FOC on a test bench: the speed imposed by a dynamometer, the drive in torque control
    (current magnitude on MTPA); by default 20 rad/s and a current step 0 -> 2 A at 0.5 s."""
    return replace(
        Scenario(
            name="foc_dynamometer",
            duration=1.5,
            drive="foc",
            dynamometer=True,
            speed_times=(0.0,),
            speed_values=(20.0,),
            current_times=(0.0, 0.5, 0.5),
            current_values=(0.0, 0.0, 2.0),
        ),
        **overrides,
    )


SCENARIOS = {
    "paper_step": paper_step,
    "paper_sine": paper_sine,
    "paper_noise": paper_noise,
    "constant": constant,
    "foc_idle_load_step": foc_idle_load_step,
    "foc_reversal": foc_reversal,
    "foc_ramp_load": foc_ramp_load,
    "foc_dynamometer": foc_dynamometer,
}

FOC_SCENARIOS = ("foc_idle_load_step", "foc_reversal", "foc_ramp_load", "foc_dynamometer")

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
