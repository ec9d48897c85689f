"""Speed estimators behind one protocol, :class:`SpeedEstimator`.

``make_estimator(motor, params)`` builds the method named by
``params.method``; ``estimate(...)`` is the array API: one call over a whole
record, the same code the streaming API runs.
"""

from __future__ import annotations

from importlib import import_module

import numpy as np

from ..methods import METHODS
from ..params import EstimatorParams, MotorParams, ParameterError
from .base import Counters, EstimateBatch, SpeedEstimator
from .flux_pll import FluxPLLEstimator
from .frequency import FrequencyEstimator
from .hybrid import HybridEstimator
from .paper import PaperEstimator
from .rls import FrequencyRLSEstimator, PaperRLSEstimator


def _estimator_class(name: str) -> type[SpeedEstimator]:
    """The class that ``METHODS[name].estimator`` (``module:Class``) names."""
    module, cls_name = METHODS[name].estimator.split(":")
    cls = getattr(import_module(f"{__name__}.{module}"), cls_name)
    if cls.method != name:
        raise TypeError(f"{cls_name}.method is {cls.method!r}, declared as {name!r}")
    return cls


#: method name -> estimator class, in the order of :data:`sensorless_speed.methods.METHODS`.
ESTIMATORS: dict[str, type[SpeedEstimator]] = {name: _estimator_class(name) for name in METHODS}


def needs_voltage(method: str) -> bool:
    """Whether ``method`` needs the voltage (False: it runs on the current alone)."""
    return METHODS[method].needs_voltage


def make_estimator(motor: MotorParams, params: EstimatorParams) -> SpeedEstimator:
    """The estimator named by ``params.method``."""
    try:
        cls = ESTIMATORS[params.method]
    except KeyError:
        raise ParameterError(
            f"estimator.method must be one of {', '.join(ESTIMATORS)}, got {params.method!r}"
        ) from None
    if METHODS[params.method].model_based and motor.lambda_m <= 0.0:
        raise ParameterError(
            f"estimator.method {params.method} needs the magnet's flux (motor.lambda_m > 0); "
            "a reluctance motor has none: use frequency or frequency_rls (n_p only)"
        )
    return cls(motor, params)


def estimate(
    t: np.ndarray,
    i_ab: np.ndarray,
    v_ab: np.ndarray,
    motor: MotorParams,
    params: EstimatorParams,
) -> EstimateBatch:
    """Array API: run a fresh estimator over a whole record."""
    return make_estimator(motor, params).update(t, i_ab, v_ab)


__all__ = [
    "ESTIMATORS",
    "Counters",
    "EstimateBatch",
    "FluxPLLEstimator",
    "FrequencyEstimator",
    "FrequencyRLSEstimator",
    "HybridEstimator",
    "PaperEstimator",
    "PaperRLSEstimator",
    "SpeedEstimator",
    "estimate",
    "make_estimator",
    "needs_voltage",
]
