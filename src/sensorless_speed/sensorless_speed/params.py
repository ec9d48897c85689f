"""Parameters of the motor, the open-loop drive and the estimators.

All parameters are frozen dataclasses in SI units. Each class validates itself
on construction and raises :class:`ParameterError` with one line that names the
offending parameter, so that nodes and the offline validator can stop with a
clear message instead of a traceback.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

from .methods import DEFAULT_GAIN, METHODS, names


class ParameterError(ValueError):
    """An invalid parameter value; the message names the parameter."""


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ParameterError(f"{name} must be a positive finite number, got {value!r}")


def _non_negative(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
        raise ParameterError(f"{name} must be a non-negative finite number, got {value!r}")


def _finite(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value)):
        raise ParameterError(f"{name} must be a finite number, got {value!r}")


def _coerce(cls: type, prefix: str, data: Mapping[str, Any] | None) -> dict[str, Any]:
    """Check keys and types of a mapping before it becomes ``cls``."""
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise ParameterError(f"{prefix} must be a mapping, got {type(data).__name__}")
    known = {f.name: f for f in fields(cls)}
    out: dict[str, Any] = {}
    for key, value in data.items():
        if key not in known:
            raise ParameterError(
                f"{prefix}.{key} is not a known parameter (known: {', '.join(sorted(known))})"
            )
        default = known[key].default
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise ParameterError(f"{prefix}.{key} must be true or false, got {value!r}")
        elif isinstance(default, (int, float)):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"{prefix}.{key} must be a number, got {value!r}")
            if isinstance(default, float):
                value = float(value)
        elif isinstance(default, str) and not isinstance(value, str):
            raise ParameterError(f"{prefix}.{key} must be a string, got {value!r}")
        elif isinstance(default, tuple):
            if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__iter__"):
                raise ParameterError(f"{prefix}.{key} must be a list of numbers, got {value!r}")
            items = list(value)
            if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in items):
                raise ParameterError(f"{prefix}.{key} must be a list of numbers, got {value!r}")
            value = tuple(float(v) for v in items)
        out[key] = value
    return out


SCALINGS = ("paper", "amplitude_invariant")


def field_defaults(cls: type) -> dict[str, Any]:
    """The declared defaults of a parameter class, before any derived value is filled in.

    (MotorParams() fills L_d = L_q = L; as node defaults those would hide a
    later ``motor.L`` override, so nodes declare these instead.)
    """
    return {f.name: f.default for f in fields(cls)}


@dataclass(frozen=True)
class MotorParams:
    """PMSM of equations (4)-(6), salient when L_d != L_q; defaults are Table 1 (FAST1M6030).

    In the rotor (d, q) frame, with omega_e = n_p omega and K the torque factor
    of ``scaling``::

        L_d di_d/dt = u_d - R i_d + omega_e L_q i_q
        L_q di_q/dt = u_q - R i_q - omega_e (L_d i_d + lambda_m)
        tau_e       = K n_p (lambda_m i_q + (L_d - L_q) i_d i_q)

    (e.g. Krause et al., *Analysis of Electric Machinery and Drive Systems*,
    3rd ed., 2013, ch. 15). With L_d = L_q = L and K = 1 this is the paper's
    (4)-(6) rotated into the rotor frame.

    Attributes
    ----------
    L : float
        Stator inductance of a non-salient motor [H]: the shorthand
        L_d = L_q = L. With L_d and L_q given, ``L`` is set to L_q, the
        inductance that single-inductance estimators use (the q axis carries
        the torque current; L_q also defines the active flux, see flux_pll).
    L_d, L_q : float
        Direct- and quadrature-axis inductances [H]; 0 (the default) means L.
        Give both or neither. The inductances in use are the properties
        :attr:`Ld` and :attr:`Lq` (L when these are unset).
    R : float
        Stator resistance [ohm].
    j : float
        Rotor inertia [kg m^2].
    n_p : int
        Number of pole pairs [-].
    lambda_m : float
        Permanent-magnet flux linkage [Wb].
    f : float
        Viscous friction coefficient [N m s/rad].
    tau_l : float
        Constant load torque [N m].
    saturation_current, saturation_ratio : float
        Magnetic saturation of the q axis (a simulated motor's; the estimators take
        L_q): at ``saturation_current`` [A] of i_q the apparent inductance psi_q / i_q
        is ``saturation_ratio`` times L_q (0 A: no saturation). The q-axis model of
        Hinkkanen et al., "Sensorless self-commissioning of synchronous reluctance
        motors at standstill without rotor locking", IEEE Trans. Ind. Appl. 53(3),
        2017, with its exponent T = 1: i_q = (a_q0 + a_qq |psi_q|) psi_q, a_q0 =
        1/L_q (:mod:`sensorless_speed.saturation`).
    scaling : str
        ``paper``: the paper's equations as printed, tau_e = n_p lambda_m i_q and
        input power i.v (a two-phase machine, or a three-phase one in
        power-invariant quantities). ``amplitude_invariant``: alpha-beta values
        are peak phase values (alpha = (2a - b - c)/3), so tau_e and the power
        carry the factor K = 3/2, as datasheets of three-phase motors give them.
    """

    L: float = 3.4e-3
    R: float = 0.47
    j: float = 1.6e-3
    n_p: int = 3
    lambda_m: float = 0.4
    f: float = 0.001
    tau_l: float = 0.01
    L_d: float = 0.0
    L_q: float = 0.0
    saturation_current: float = 0.0
    saturation_ratio: float = 1.0
    scaling: str = "paper"

    def __post_init__(self) -> None:
        _non_negative("motor.L_d", self.L_d)
        _non_negative("motor.L_q", self.L_q)
        if (self.L_d == 0) != (self.L_q == 0):
            raise ParameterError(
                "motor.L_d and motor.L_q must be given together (or neither, for L_d = L_q = L)"
            )
        if self.L_d == 0:
            # non-salient: L is the inductance of both axes (L_d, L_q stay unset,
            # so that replace(motor, L=...) changes it)
            _positive("motor.L", self.L)
        else:
            object.__setattr__(self, "L", float(self.L_q))
        _positive("motor.R", self.R)
        _positive("motor.j", self.j)
        # 0: a synchronous reluctance motor (the parameter-free methods need only n_p)
        _non_negative("motor.lambda_m", self.lambda_m)
        _non_negative("motor.f", self.f)
        _finite("motor.tau_l", self.tau_l)
        if (
            isinstance(self.n_p, bool)
            or not isinstance(self.n_p, (int, float))
            or (not float(self.n_p).is_integer() or self.n_p < 1)
        ):
            raise ParameterError(f"motor.n_p must be a positive integer, got {self.n_p!r}")
        object.__setattr__(self, "n_p", int(self.n_p))
        _non_negative("motor.saturation_current", self.saturation_current)
        if self.saturation_current and not 0.0 < self.saturation_ratio <= 1.0:
            raise ParameterError(
                f"motor.saturation_ratio must lie in (0, 1], got {self.saturation_ratio!r}"
            )
        if self.scaling not in SCALINGS:
            raise ParameterError(
                f"motor.scaling must be one of {', '.join(SCALINGS)}, got {self.scaling!r}"
            )

    @property
    def Ld(self) -> float:
        """d-axis inductance in use [H]: L_d, or L for a non-salient motor."""
        return self.L_d if self.L_d else self.L

    @property
    def Lq(self) -> float:
        """q-axis inductance in use [H]: L_q, or L for a non-salient motor."""
        return self.L_q if self.L_q else self.L

    @property
    def salient(self) -> bool:
        """True when the two inductances differ (or the q axis saturates)."""
        return self.Ld != self.Lq or self.saturates

    @property
    def saturates(self) -> bool:
        """True when the q axis saturates (``saturation_current`` > 0, ratio < 1)."""
        return self.saturation_current > 0.0 and self.saturation_ratio < 1.0

    @property
    def torque_factor(self) -> float:
        """K of the torque and power equations: 1 (``paper``) or 3/2 (``amplitude_invariant``)."""
        return 1.0 if self.scaling == "paper" else 1.5

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, prefix: str = "motor") -> MotorParams:
        """Build from a (possibly partial) mapping such as a YAML section."""
        return cls(**_coerce(cls, prefix, data))


DRIVE_MODES = ("auto", "open_loop", "foc")
CONVERTERS = ("zoh", "pwm")
ANTI_WINDUPS = ("excess", "realizable")


@dataclass(frozen=True)
class DriveParams:
    """The drive: the paper's open-loop voltage drive (37)-(40) or field-oriented control.

    Attributes
    ----------
    mode : str
        ``open_loop`` (37)-(40), ``foc`` (sensored field-oriented control, see
        :mod:`sensorless_speed.foc`), or ``auto``: the drive the scenario is
        written for (open loop for the paper's scenarios, FOC for ``foc_*``).
    A0 : float
        Voltage amplitude set-point [V] (open loop). The paper uses 60 V.
    lambda1, lambda2 : float
        Poles of the set-point filter lambda1 lambda2 / ((p + lambda1)(p + lambda2))
        applied to both the amplitude and the electrical frequency [rad/s]
        (open loop). The paper does not give them; the defaults start the motor
        smoothly.
    current_bandwidth : float
        Closed-loop bandwidth alpha_c of the dq current controllers [rad/s] (FOC).
    speed_bandwidth : float
        Bandwidth alpha_s of the speed controller [rad/s] (FOC).
    u_dc : float
        DC-bus voltage [V] (FOC); the linear modulation range is |u| <= u_dc/sqrt(3).
    i_max : float
        Current limit [A, peak] (FOC).
    converter : str
        ``zoh``: the period's mean voltage held over the period; ``pwm``:
        carrier-comparison PWM (symmetric triangle, current sampled at the
        carrier peak) switching between -u_dc/2 and +u_dc/2 per phase.
    computational_delay : bool
        The voltage computed from the sample at t_k is applied from t_{k+1}
        (one period of delay, as a real drive computes), else at once.
    dead_time : float
        Inverter dead time [s]: each phase loses (or gains) dead_time/T_s of its
        duty cycle against the sign of its current.
    current_lsb : float
        ADC quantisation step of the phase currents [A]; 0 is ideal.
    current_noise_std : float
        Standard deviation of white noise on each sampled phase current [A].
    current_offset_a, current_offset_b : float
        DC offsets of the two phase-current sensors (phases a and b) [A]: the
        residual a drive's offset calibration leaves (0.5-1 % of the range).
    current_gain_b : float
        Gain of the phase-b sensor relative to phase a [-] (1.02: 2 % mismatch).
    magnetizing_current : float
        Least d-axis current reference [A] (FOC): a reluctance motor (no magnet,
        L_d > L_q) has no flux, hence no voltage to estimate from, at zero current;
        its drives keep a magnetizing current. 0 (the default): MTPA alone.
    anti_windup : str
        How the current controllers' integrators meet the voltage limit (FOC), as drives
        differ: ``excess`` (the default) gives the whole excess u_lim - u back to the
        integrators each period (a unit back-calculation: the integrator never holds
        more than the limit realizes, but on a motor of small R / L a saturating step
        creeps towards its reference for L / R); ``realizable``, the realizable
        reference of Harnefors and Nee (IEEE Trans. Ind. Appl. 34(1), 1998): the
        integrators see the error the limited voltage realizes, e + (u_lim - u) / k_p,
        and a saturating step settles as soon as the limit allows.
    """

    mode: str = "auto"
    A0: float = 60.0
    lambda1: float = 2.0
    lambda2: float = 5.0
    current_bandwidth: float = 2 * math.pi * 200.0
    speed_bandwidth: float = 2 * math.pi * 10.0
    u_dc: float = 150.0
    i_max: float = 20.0
    converter: str = "zoh"
    computational_delay: bool = True
    dead_time: float = 0.0
    current_lsb: float = 0.0
    current_noise_std: float = 0.0
    current_offset_a: float = 0.0
    current_offset_b: float = 0.0
    current_gain_b: float = 1.0
    magnetizing_current: float = 0.0
    anti_windup: str = "excess"

    def __post_init__(self) -> None:
        if self.anti_windup not in ANTI_WINDUPS:
            raise ParameterError(
                f"drive.anti_windup must be one of {', '.join(ANTI_WINDUPS)}, "
                f"got {self.anti_windup!r}"
            )
        if self.mode not in DRIVE_MODES:
            raise ParameterError(
                f"drive.mode must be one of {', '.join(DRIVE_MODES)}, got {self.mode!r}"
            )
        if self.converter not in CONVERTERS:
            raise ParameterError(
                f"drive.converter must be one of {', '.join(CONVERTERS)}, got {self.converter!r}"
            )
        _non_negative("drive.A0", self.A0)
        _positive("drive.lambda1", self.lambda1)
        _positive("drive.lambda2", self.lambda2)
        for key in ("current_bandwidth", "speed_bandwidth", "u_dc", "i_max"):
            _positive(f"drive.{key}", getattr(self, key))
        for key in ("dead_time", "current_lsb", "current_noise_std", "magnetizing_current"):
            _non_negative(f"drive.{key}", getattr(self, key))
        _finite("drive.current_offset_a", self.current_offset_a)
        _finite("drive.current_offset_b", self.current_offset_b)
        _positive("drive.current_gain_b", self.current_gain_b)
        if self.speed_bandwidth * 4 > self.current_bandwidth:
            raise ParameterError(
                "drive.speed_bandwidth must be at most a quarter of drive.current_bandwidth, "
                f"got {self.speed_bandwidth:g} and {self.current_bandwidth:g} rad/s"
            )

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, prefix: str = "drive") -> DriveParams:
        """Build from a (possibly partial) mapping such as a YAML section."""
        return cls(**_coerce(cls, prefix, data))


#: Methods whose gain is in regressor units (a gain of 0 means DEFAULT_GAIN).
PAPER_METHODS = names(law="gradient")


@dataclass(frozen=True)
class EstimatorParams:
    """Settings of a speed estimator.

    Attributes
    ----------
    method : str
        ``paper`` (regression (33), gradient law (34)), ``frequency``
        (rotation rates of the filtered current and voltage vectors, fused by
        their SNR, normalised gradient law), or ``paper_rls`` /
        ``frequency_rls`` (the same regressions solved by recursive least
        squares with forgetting), or ``flux_pll`` (the
        baseline flux observer with a phase-locked loop; needs motor.R).
    gain : float
        Adaptation gain k of the gradient law [paper: (rad/s)^-2 s^-1 per unit
        regressor; frequency, frequency_rls, flux_pll: 1/s, the bandwidth of
        the speed law]. 0 (the default): ``paper`` and ``paper_rls`` use
        DEFAULT_GAIN = 20, the frequency methods and flux_pll choose their
        bandwidth from the signals (:mod:`sensorless_speed.tracking`).
    filter_T : float
        Time constant T of filter (11) [s] (``frequency`` only).
    omega0 : float
        Initial estimate omega_hat(0) [rad/s, mechanical].
    min_snr : float
        Excitation floor: a signal (current or voltage) carries information
        when its amplitude exceeds min_snr times its own noise RMS, estimated
        from the signal (:mod:`sensorless_speed.excitation`); below it for
        every signal a method uses, the estimate is held [-].
    noise_tau : float
        Time constant of the running noise estimate [s].
    min_current, min_voltage : float
        Smallest noise RMS assumed for the current [A] and the voltage [V]:
        the resolution floor of a real measurement chain (1 uA and 1 uV are
        below any drive's ADC, from watt to 100-kW motors).
    variance_tau : float
        Time constant of the running variance reported with the estimate [s].
    forgetting_tau : float
        Memory of the RLS methods [s] (forgetting factor exp(-dt/forgetting_tau));
        0 (the default): 1/gain for ``paper_rls`` (the gradient law's bandwidth),
        2/bandwidth for ``frequency_rls`` (the bandwidth chosen from the signals).
    offset_tau : float
        Longest memory of the sensor-offset estimates of the frequency methods
        and of flux_pll's flux DC [s]: they average over OFFSET_RADIANS = 20
        electrical radians, at most offset_tau, learning only where those
        fit (above 20 / offset_tau rad/s electrical; frozen below).
    noise_budget : float
        Relative noise of the estimate that the automatic bandwidth allows
        [-] (1e-4: 0.01 % of the speed, RMS); the frequency methods and
        flux_pll without ``gain``.
    min_bandwidth : float
        Lowest automatic bandwidth [1/s].
    rls_prior : float
        Weight of omega0 as prior information of the RLS methods, in excited
        samples [-] (each excited sample weighs 1).
    observer_rate : float
        gamma lambda_m^2 of the flux observer [1/s] (``flux_pll``): the rate of its
        radial correction, at most |omega_e| / ``tracking.OBSERVER_RADIANS`` (3 |omega_e|).
    pll_bandwidth : float
        Natural frequency w_n of the PLL [rad/s] (``flux_pll``, damping 1);
        0 (the default): a quarter of the electrical speed, at least 50 rad/s and
        at least sqrt(|a_e| / 0.01 rad) for the speed law's electrical acceleration
        a_e (``tracking.pll_bandwidth``: a ramp is followed with 3.3 mrad of lag).
    dead_time_voltage : float
        The inverter's dead-time voltage u_dt [V] (about u_dc t_dead f_pwm):
        ``flux_pll`` takes u_dt s(i) out of the voltage it integrates, s the
        Clarke transform of the phase currents' signs (a reference voltage is
        off by that much), faded out as the current falls into its noise
        (``tracking.dead_time_sign``). 0 (the default): none. ``motor_identify`` estimates it.
    voltage_delay : float
        How long the recorded voltage takes to act on the motor [s], counted from its
        stamp to the middle of the time it acts: 0 for point samples of a continuous
        voltage (the paper's open-loop drive; the default); half a period (0.5 / f_s)
        for a reference held over the period after its stamp (the suite's FOC
        simulator records that; config/foc_*.yaml give it); 1.5 / f_s for a drive that
        records the reference it applies a period later. The model observers
        (``flux_pll``, ``hybrid``) place up to half a period of it in the step they
        integrate (``tracking.hold_fraction``: exact for a held voltage) and take the
        rest out of the angle they give (omega_e times it: the virtual encoder's, the
        angle error offline), with the current and the dead-time signs the step pairs
        with placed as late (on the IPM given 1.5 / f_s: 0.88 degrees RMS for flux_pll,
        0.17 for hybrid, against 0.22 / 0.18 for a held voltage at 0.5 / f_s). Wrong
        by half a period, the angle is off by omega_e / (2 f_s) (on the IPM at 4 kHz,
        1.6 degrees RMS for 0.22).
    """

    method: str = "paper"
    gain: float = 0.0
    filter_T: float = 0.01
    omega0: float = 0.0
    min_snr: float = 3.0
    noise_tau: float = 0.1
    min_current: float = 1e-6
    min_voltage: float = 1e-6
    variance_tau: float = 1.0
    forgetting_tau: float = 0.0
    rls_prior: float = 1e-6
    observer_rate: float = 500.0
    pll_bandwidth: float = 0.0
    offset_tau: float = 0.1
    noise_budget: float = 1e-4
    min_bandwidth: float = 2.0
    dead_time_voltage: float = 0.0
    voltage_delay: float = 0.0

    def __post_init__(self) -> None:
        if self.method not in METHODS:  # the table of sensorless_speed.methods
            raise ParameterError(
                f"estimator.method must be one of {', '.join(METHODS)}, got {self.method!r}"
            )
        _non_negative("estimator.gain", self.gain)
        _positive("estimator.filter_T", self.filter_T)
        _finite("estimator.omega0", self.omega0)
        _non_negative("estimator.min_snr", self.min_snr)
        _positive("estimator.noise_tau", self.noise_tau)
        _positive("estimator.min_current", self.min_current)
        _positive("estimator.min_voltage", self.min_voltage)
        _positive("estimator.variance_tau", self.variance_tau)
        _non_negative("estimator.forgetting_tau", self.forgetting_tau)
        _positive("estimator.offset_tau", self.offset_tau)
        _positive("estimator.noise_budget", self.noise_budget)
        _positive("estimator.min_bandwidth", self.min_bandwidth)
        _positive("estimator.rls_prior", self.rls_prior)
        _positive("estimator.observer_rate", self.observer_rate)
        _non_negative("estimator.pll_bandwidth", self.pll_bandwidth)
        _non_negative("estimator.dead_time_voltage", self.dead_time_voltage)
        _non_negative("estimator.voltage_delay", self.voltage_delay)

    @property
    def auto_bandwidth(self) -> bool:
        """No gain given: the tracking methods choose their bandwidth from the signals."""
        return self.gain == 0.0

    def law_gain(self, method: str | None = None) -> float:
        """The gain the method's law uses: ``gain``, or for gain 0 DEFAULT_GAIN
        (paper methods) and 0 = automatic (the others)."""
        if self.gain > 0.0:
            return self.gain
        method = method or self.method
        return DEFAULT_GAIN if method in PAPER_METHODS else 0.0

    def rls_memory(self, method: str | None = None) -> float:
        """forgetting_tau in use [s]; 0 = from the bandwidth (frequency_rls, automatic)."""
        if self.forgetting_tau > 0.0:
            return self.forgetting_tau
        g = self.law_gain(method)
        return 1.0 / g if (method or self.method) in PAPER_METHODS else 0.0

    @classmethod
    def from_mapping(
        cls, data: Mapping[str, Any] | None, prefix: str = "estimator"
    ) -> EstimatorParams:
        """Build from a (possibly partial) mapping such as a YAML section."""
        return cls(**_coerce(cls, prefix, data))

    def with_method(self, method: str) -> EstimatorParams:
        """The same settings with another method."""
        return replace(self, method=method)
