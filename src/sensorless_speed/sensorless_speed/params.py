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
        out[key] = value
    return out


@dataclass(frozen=True)
class MotorParams:
    """Non-salient PMSM of equations (4)-(6); defaults are Table 1 (FAST1M6030).

    Attributes
    ----------
    L : float
        Stator inductance [H].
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
    """

    L: float = 3.4e-3
    R: float = 0.47
    j: float = 1.6e-3
    n_p: int = 3
    lambda_m: float = 0.4
    f: float = 0.001
    tau_l: float = 0.01

    def __post_init__(self) -> None:
        _positive("motor.L", self.L)
        _positive("motor.R", self.R)
        _positive("motor.j", self.j)
        _positive("motor.lambda_m", self.lambda_m)
        _non_negative("motor.f", self.f)
        _finite("motor.tau_l", self.tau_l)
        if (
            isinstance(self.n_p, bool)
            or not isinstance(self.n_p, (int, float))
            or (not float(self.n_p).is_integer() or self.n_p < 1)
        ):
            raise ParameterError(f"motor.n_p must be a positive integer, got {self.n_p!r}")
        object.__setattr__(self, "n_p", int(self.n_p))

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, prefix: str = "motor") -> MotorParams:
        """Build from a (possibly partial) mapping such as a YAML section."""
        return cls(**_coerce(cls, prefix, data))


@dataclass(frozen=True)
class DriveParams:
    """Open-loop voltage drive (37)-(40).

    Attributes
    ----------
    A0 : float
        Voltage amplitude set-point [V]. The paper uses 60 V.
    lambda1, lambda2 : float
        Poles of the set-point filter lambda1 lambda2 / ((p + lambda1)(p + lambda2))
        applied to both the amplitude and the electrical frequency [rad/s].
        The paper does not give them; the defaults start the motor smoothly.
    """

    A0: float = 60.0
    lambda1: float = 2.0
    lambda2: float = 5.0

    def __post_init__(self) -> None:
        _non_negative("drive.A0", self.A0)
        _positive("drive.lambda1", self.lambda1)
        _positive("drive.lambda2", self.lambda2)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, prefix: str = "drive") -> DriveParams:
        """Build from a (possibly partial) mapping such as a YAML section."""
        return cls(**_coerce(cls, prefix, data))


METHODS = ("paper", "frequency", "paper_rls", "frequency_rls", "flux_pll")


@dataclass(frozen=True)
class EstimatorParams:
    """Settings of a speed estimator.

    Attributes
    ----------
    method : str
        ``paper`` (regression (33), gradient law (34)), ``frequency``
        (rotation rate of the filtered current vector, normalised gradient
        law), or ``paper_rls`` / ``frequency_rls`` (the same regressions solved
        by recursive least squares with forgetting), or ``flux_pll`` (the
        baseline flux observer with a phase-locked loop; needs motor.R).
    gain : float
        Adaptation gain k of the gradient law [paper: (rad/s)^-2 s^-1 per unit
        regressor; frequency: 1/s, the bandwidth of the normalised law].
    filter_T : float
        Time constant T of filter (11) [s] (``frequency`` only).
    omega0 : float
        Initial estimate omega_hat(0) [rad/s, mechanical].
    min_excitation : float
        Regressor magnitude below which a sample carries no information and
        the law does not adapt [units of phi].
    variance_tau : float
        Time constant of the running variance reported with the estimate [s].
    forgetting_tau : float
        Memory of the RLS methods [s] (forgetting factor exp(-dt/forgetting_tau)).
    rls_prior : float
        Weight of omega0 as prior information of the RLS methods [phi^2 units].
    observer_rate : float
        gamma lambda_m^2 of the flux observer [1/s] (``flux_pll``).
    pll_bandwidth : float
        Natural frequency w_n of the PLL [rad/s] (``flux_pll``, damping 1).
    """

    method: str = "paper"
    gain: float = 20.0
    filter_T: float = 0.01
    omega0: float = 0.0
    min_excitation: float = 1e-9
    variance_tau: float = 1.0
    forgetting_tau: float = 0.2
    rls_prior: float = 1e-6
    observer_rate: float = 500.0
    pll_bandwidth: float = 100.0

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ParameterError(
                f"estimator.method must be one of {', '.join(METHODS)}, got {self.method!r}"
            )
        _positive("estimator.gain", self.gain)
        _positive("estimator.filter_T", self.filter_T)
        _finite("estimator.omega0", self.omega0)
        _non_negative("estimator.min_excitation", self.min_excitation)
        _positive("estimator.variance_tau", self.variance_tau)
        _positive("estimator.forgetting_tau", self.forgetting_tau)
        _positive("estimator.rls_prior", self.rls_prior)
        _positive("estimator.observer_rate", self.observer_rate)
        _positive("estimator.pll_bandwidth", self.pll_bandwidth)

    @classmethod
    def from_mapping(
        cls, data: Mapping[str, Any] | None, prefix: str = "estimator"
    ) -> EstimatorParams:
        """Build from a (possibly partial) mapping such as a YAML section."""
        return cls(**_coerce(cls, prefix, data))

    def with_method(self, method: str) -> EstimatorParams:
        """The same settings with another method."""
        return replace(self, method=method)
