"""Speed estimators behind one protocol, :class:`SpeedEstimator`.

``make_estimator(motor, params)`` builds the method named by
``params.method``; ``estimate(...)`` is the array API: one call over a whole
record, the same code the streaming API runs.
"""

from __future__ import annotations

import numpy as np

from ..params import EstimatorParams, MotorParams, ParameterError
from .base import Counters, EstimateBatch, SpeedEstimator
from .flux_pll import FluxPLLEstimator
from .frequency import FrequencyEstimator
from .paper import PaperEstimator
from .rls import FrequencyRLSEstimator, PaperRLSEstimator

ESTIMATORS: dict[str, type[SpeedEstimator]] = {
    cls.method: cls
    for cls in (
        PaperEstimator,
        FrequencyEstimator,
        PaperRLSEstimator,
        FrequencyRLSEstimator,
        FluxPLLEstimator,
    )
}


def needs_voltage(method: str) -> bool:
    """Whether ``method`` needs the voltage (False: it runs on the current alone)."""
    return ESTIMATORS[method].needs_voltage


def make_estimator(motor: MotorParams, params: EstimatorParams) -> SpeedEstimator:
    """The estimator named by ``params.method``."""
    try:
        cls = ESTIMATORS[params.method]
    except KeyError:
        raise ParameterError(
            f"estimator.method must be one of {', '.join(ESTIMATORS)}, got {params.method!r}"
        ) from None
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
    "PaperEstimator",
    "PaperRLSEstimator",
    "SpeedEstimator",
    "estimate",
    "make_estimator",
    "needs_voltage",
]
