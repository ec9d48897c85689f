"""Integration of the PMSM (4)-(6) driven open loop by (37)-(40), or under FOC.

The state (i1, i2, omega, theta, A1, A, xi1, xi, phase) is integrated by the
classical fourth-order Runge-Kutta method with a fixed step of at most
``max_step`` seconds, several steps per output sample. The default 0.25 ms
keeps the error far below the estimators' tolerances: over 5 s of paper_step
it differs from a 25 us reference run by 2e-7 rad/s in omega and 2.4e-7 A in
current (1e-8 relative), while 1 ms would give 5e-5 rad/s.

Samples lie on the uniform grid t_k = k / sample_rate (rounded to whole
nanoseconds, as ROS stamps carry them); each one holds the instantaneous
current, voltage and mechanical state at t_k.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .drive import drive_derivatives, voltage
from .foc import FocController
from .inverter import duty_cycles, mean_voltage, measure_current, pwm_segments, with_dead_time
from .model import electrical_torque, motor_derivatives
from .noise import ShapedNoise
from .params import DriveParams, MotorParams, ParameterError
from .scenarios import Scenario
from .thermal import motor_at


@dataclass
class Samples:
    """A record of sampled signals (all arrays share the first dimension).

    Attributes
    ----------
    t : ndarray (n,)
        Sample times [s].
    i_ab : ndarray (n, 2)
        Measured stator current (alpha, beta) [A], noise included.
    v_ab : ndarray (n, 2)
        Stator voltage (alpha, beta) [V].
    omega : ndarray (n,) or None
        True mechanical speed [rad/s], when known.
    theta : ndarray (n,) or None
        True mechanical rotor angle [rad], when known.
    tau_e : ndarray (n,) or None
        Electrical torque [N m], when known.
    i_ab_true : ndarray (n, 2) or None
        Current without measurement noise, when known.
    omega_ref : ndarray (n,) or None
        Speed reference of a FOC drive [rad/s], when there is one.
    """

    t: np.ndarray
    i_ab: np.ndarray
    v_ab: np.ndarray
    omega: np.ndarray | None = None
    theta: np.ndarray | None = None
    tau_e: np.ndarray | None = None
    i_ab_true: np.ndarray | None = None
    omega_ref: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.t)

    @staticmethod
    def concatenate(parts: list[Samples]) -> Samples:
        """Join records in time order."""

        def cat(name: str) -> np.ndarray | None:
            arrays = [getattr(p, name) for p in parts]
            if any(a is None for a in arrays):
                return None
            return np.concatenate(arrays)

        return Samples(**{name: cat(name) for name in Samples.__dataclass_fields__})


def rk4_step(rhs, t: float, x: list[float], h: float) -> list[float]:
    """One classical fourth-order Runge-Kutta step of dx/dt = rhs(t, x) over h [s]."""
    k1 = rhs(t, x)
    k2 = rhs(t + 0.5 * h, [a + 0.5 * h * b for a, b in zip(x, k1)])
    k3 = rhs(t + 0.5 * h, [a + 0.5 * h * b for a, b in zip(x, k2)])
    k4 = rhs(t + h, [a + h * b for a, b in zip(x, k3)])
    h6 = h / 6.0
    return [a + h6 * (b + 2.0 * c + 2.0 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4)]


class _SimulatorBase:
    """What both simulators share: settings, the sample counter, the true speed."""

    def __init__(self, motor, drive, scenario, sample_rate, max_step, seed, state_size):
        if not (sample_rate > 0 and math.isfinite(sample_rate)):
            raise ValueError(f"sample_rate must be positive, got {sample_rate!r}")
        if not max_step > 0:
            raise ValueError(f"max_step must be positive, got {max_step!r}")
        self.motor = motor
        #: the motor being integrated now (``motor`` warmed by the scenario's profiles)
        self.plant = motor
        self.drive = drive
        self.scenario = scenario
        self.sample_rate = float(sample_rate)
        self.substeps = max(1, math.ceil(1.0 / (self.sample_rate * max_step)))
        self.noise = ShapedNoise(scenario.noise_power, 1.0 / self.sample_rate, 2, seed)
        self.k = 0  # index of the next sample to emit
        self.x = [0.0] * state_size  # i1, i2, omega, theta first

    @property
    def omega(self) -> float:
        """True mechanical speed at the next sample [rad/s]."""
        return self.x[2]


def _torque(i_true, theta, motor, plants) -> np.ndarray:
    """tau_e of the samples, each with the plant of its period (a warming motor's flux)."""
    if all(p is motor for p in plants):
        return electrical_torque(i_true, theta, motor)
    return np.array(
        [electrical_torque(i_true[k : k + 1], theta[k : k + 1], p)[0] for k, p in enumerate(plants)]
    )


def sample_time(k: int, sample_rate: float) -> float:
    """Time of sample k [s], rounded to whole nanoseconds as a ROS stamp holds it.

    Live, recorded and offline runs then see bit-identical sample times.
    """
    return round(k * 1e9 / sample_rate) / 1e9


class Simulator(_SimulatorBase):
    """Streaming simulation of motor, drive and current noise.

    Parameters
    ----------
    motor, drive, scenario
        Plant, open-loop drive and set-points.
    sample_rate : float
        Output sample rate [Hz].
    max_step : float
        Largest RK4 step [s].
    seed : int
        Seed of the measurement noise.
    """

    def __init__(
        self,
        motor: MotorParams,
        drive: DriveParams,
        scenario: Scenario,
        sample_rate: float = 1000.0,
        max_step: float = 2.5e-4,
        seed: int = 0,
    ):
        # state: i1, i2, omega, theta, A1, A, xi1, xi, phase
        super().__init__(motor, drive, scenario, sample_rate, max_step, seed, 9)

    @property
    def t(self) -> float:
        """Time of the next sample [s]."""
        return self.k / self.sample_rate

    def _rhs(self, t: float, x: list[float]) -> list[float]:
        sc = self.scenario
        i1, i2, omega, theta, A1, A, xi1, xi, phase = x
        dA1, dA, dxi1, dxi, dphase = drive_derivatives(
            A1, A, xi1, xi, self.drive.A0, sc.xi0_at(t), self.drive
        )
        v1, v2 = voltage(A, phase)
        di1, di2, domega, dtheta = motor_derivatives(
            i1, i2, omega, theta, v1, v2, sc.tau_l_at(t, self.motor.tau_l), self.plant
        )
        return [di1, di2, domega, dtheta, dA1, dA, dxi1, dxi, dphase]

    def _step(self, t: float, x: list[float], h: float) -> list[float]:
        return rk4_step(self._rhs, t, x, h)

    def run(self, n: int) -> Samples:
        """Emit the next ``n`` samples (the first call starts with t = 0)."""
        out = np.empty((n, 9))
        t_out = np.empty(n)
        plants = []
        fs = self.sample_rate
        h = 1.0 / (fs * self.substeps)
        x = self.x
        for m in range(n):
            k = self.k + m
            t_out[m] = sample_time(k, fs)
            out[m] = x
            t0 = k / fs
            self.plant = motor_at(self.motor, self.scenario, t0)
            plants.append(self.plant)
            for s in range(self.substeps):
                x = self._step(t0 + s * h, x, h)
        self.x = x
        self.k += n
        i_true = out[:, 0:2]
        A = out[:, 5]
        phase = out[:, 8]
        v_ab = np.column_stack((A * np.cos(phase), A * np.sin(phase)))
        i_meas = i_true + self.noise.draw(n)
        return Samples(
            t=t_out,
            i_ab=i_meas,
            v_ab=v_ab,
            omega=out[:, 2].copy(),
            theta=out[:, 3].copy(),
            tau_e=_torque(i_true, out[:, 3], self.motor, plants),
            i_ab_true=i_true.copy(),
        )


class FocSimulator(_SimulatorBase):
    """Streaming simulation of the motor under sensored FOC (:mod:`.foc`, :mod:`.inverter`).

    Sample k at t_k = k T_s: the current is sampled (measurement chain of
    :mod:`.inverter` plus the scenario's W(s) noise), the controller computes
    the next voltage from it, and the period [t_k, t_k+1) is integrated with
    the voltage due in it (computed at t_k-1 with the computational delay):
    held (``zoh``) or switched (``pwm``, one RK4 step per switching segment).
    The published voltage of sample k is the controller's voltage for that
    period: its reference within the linear range, what a drive knows; the
    dead-time error is in the plant only. A scenario with ``current_times``
    controls the current magnitude on MTPA instead of the speed; with
    ``dynamometer`` the speed follows its profile. Parameters as :class:`Simulator`.
    """

    def __init__(
        self,
        motor: MotorParams,
        drive: DriveParams,
        scenario: Scenario,
        sample_rate: float = 10000.0,
        max_step: float = 2.5e-4,
        seed: int = 0,
    ):
        if not scenario.speed_times:
            raise ParameterError(
                f"scenario {scenario.name} has no speed reference (scenario.speed_times) "
                "for drive.mode foc"
            )
        super().__init__(motor, drive, scenario, sample_rate, max_step, seed, 4)
        self.Ts = 1.0 / self.sample_rate
        self.controller = FocController(motor, drive, self.Ts)
        self._rng = np.random.default_rng(seed + 1_000_003)
        self.u_next = (0.0, 0.0)  # voltage of the coming period
        if scenario.dynamometer:
            self.x[2] = scenario.speed_ref_at(0.0)

    def _rhs(self, t: float, x: list[float], u1: float, u2: float) -> list[float]:
        sc = self.scenario
        tau_l = sc.tau_l_at(t, self.motor.tau_l)
        d = list(motor_derivatives(x[0], x[1], x[2], x[3], u1, u2, tau_l, self.plant))
        if sc.dynamometer:  # the load machine holds the speed on its profile
            d[2] = sc.imposed_acceleration(t)
        return d

    def _rk4(self, t: float, x: list[float], h: float, u1: float, u2: float) -> list[float]:
        return rk4_step(lambda tt, xx: self._rhs(tt, xx, u1, u2), t, x, h)

    def run(self, n: int) -> Samples:
        """Emit the next ``n`` samples (the first call starts with t = 0)."""
        d = self.drive
        fs = self.sample_rate
        Ts = self.Ts
        ctl = self.controller
        sc = self.scenario
        shaped = self.noise.draw(n)
        white = (
            d.current_noise_std * self._rng.standard_normal((n, 2))
            if d.current_noise_std > 0
            else np.zeros((n, 2))
        )
        state = np.empty((n, 4))
        i_meas = np.empty((n, 2))
        v_pub = np.empty((n, 2))
        w_ref = np.empty(n)
        t_out = np.empty(n)
        plants = []
        x = self.x
        pwm = d.converter == "pwm"
        h_zoh = Ts / self.substeps
        for m in range(n):
            k = self.k + m
            t0 = k / fs
            t_out[m] = sample_time(k, fs)
            if sc.dynamometer:  # on its profile at every sample (no drift at its corners)
                x = [x[0], x[1], sc.speed_ref_at(t0), x[3]]
            # the plant over this period (a warming motor's R and lambda_m; the controller
            # keeps its cold model)
            self.plant = motor_at(self.motor, sc, t0)
            plants.append(self.plant)
            state[m] = x
            i1, i2 = measure_current(
                x[0],
                x[1],
                white[m, 0],
                white[m, 1],
                d.current_lsb,
                d.current_offset_a,
                d.current_offset_b,
                d.current_gain_b,
            )
            i1 += shaped[m, 0]
            i2 += shaped[m, 1]
            i_meas[m] = (i1, i2)
            w_ref[m] = sc.speed_ref_at(t0)
            i_s = sc.current_at(t0)
            if i_s is not None:
                ctl.torque_control(i_s)
            u_new = ctl.step(i1, i2, x[3], x[2], w_ref[m])
            if d.computational_delay:
                u_now, self.u_next = self.u_next, u_new
            else:
                u_now = u_new
            v_pub[m] = u_now
            duties = duty_cycles(u_now[0], u_now[1], d.u_dc)
            duties = with_dead_time(duties, x[0], x[1], d.dead_time, Ts)
            if pwm:
                t = t0
                for dur, u1, u2 in pwm_segments(duties, d.u_dc, Ts):
                    x = self._rk4(t, x, dur, u1, u2)
                    t += dur
            else:
                u1, u2 = mean_voltage(duties, d.u_dc)
                for s in range(self.substeps):
                    x = self._rk4(t0 + s * h_zoh, x, h_zoh, u1, u2)
        self.x = x
        self.k += n
        i_true = state[:, 0:2].copy()
        return Samples(
            t=t_out,
            i_ab=i_meas,
            v_ab=v_pub,
            omega=state[:, 2].copy(),
            theta=state[:, 3].copy(),
            tau_e=_torque(i_true, state[:, 3], self.motor, plants),
            i_ab_true=i_true,
            omega_ref=w_ref,
        )


def recorded_voltage_delay(mode: str, sample_rate: float) -> float:
    """The delay of the voltage these simulators record [s] (``estimator.voltage_delay``:
    from its stamp to the middle of the time it acts): the FOC drive's is the voltage it
    holds over the period after the stamp (half a period); the open-loop drive's are
    point samples of a continuous voltage (0)."""
    return 0.5 / sample_rate if mode == "foc" else 0.0


def drive_mode(drive: DriveParams, scenario: Scenario) -> str:
    """The drive in use: ``drive.mode``, or the scenario's own when it is ``auto``."""
    return scenario.drive if drive.mode == "auto" else drive.mode


def make_simulator(
    motor: MotorParams,
    drive: DriveParams,
    scenario: Scenario,
    sample_rate: float = 1000.0,
    max_step: float = 2.5e-4,
    seed: int = 0,
) -> Simulator | FocSimulator:
    """The open-loop or the FOC simulator, as ``drive.mode`` and the scenario say."""
    if drive_mode(drive, scenario) == "foc":
        return FocSimulator(motor, drive, scenario, sample_rate, max_step, seed)
    if scenario.drive == "foc":
        raise ParameterError(
            f"scenario {scenario.name} is written for drive.mode foc, not open_loop"
        )
    return Simulator(motor, drive, scenario, sample_rate, max_step, seed)


def simulate(
    scenario: Scenario,
    motor: MotorParams | None = None,
    drive: DriveParams | None = None,
    sample_rate: float = 1000.0,
    duration: float | None = None,
    seed: int = 0,
    max_step: float = 2.5e-4,
) -> Samples:
    """Simulate a whole scenario (``duration`` defaults to the scenario's)."""
    motor = motor or MotorParams()
    drive = drive or DriveParams()
    sim = make_simulator(motor, drive, scenario, sample_rate, max_step, seed)
    T = scenario.duration if duration is None else duration
    return sim.run(int(round(T * sample_rate)) + 1)
