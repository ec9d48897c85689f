"""What motor identification fits and how it is asked: the parameters, their units,
the options (:class:`IdentifyOptions`) and the error it raises.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: The fitted quantities: written to the params file (u_dt as
#: estimator.dead_time_voltage, where it is determined).
PARAMETERS = ("lambda_m", "R", "L_q", "L_d", "u_dt", "offset_alpha", "offset_beta")


#: How many there are (the speed corrections follow them in a parameter vector).
N_PAR = len(PARAMETERS)


#: Units of the printed values.
UNITS = {
    "lambda_m": "Wb",
    "R": "ohm",
    "L_q": "H",
    "L_d": "H",
    "u_dt": "V",
    "offset_alpha": "A",
    "offset_beta": "A",
}


class IdentificationError(ValueError):
    """The recording identifies nothing (one line, for the CLI's exit 2)."""


@dataclass(frozen=True)
class IdentifyOptions:
    """Settings of :func:`identify`.

    Attributes
    ----------
    rotation : float
        Electrical rotation a window spans [rad] (I2).
    max_window_s : float
        Longest window [s]: at lower speeds the window spans less rotation,
        and one that spans less than ``min_rotation`` is not used.
    min_rotation : float
        Smallest electrical rotation of a usable window [rad].
    blocks : int
        Contiguous parts of the recording for the jackknife standard errors.
    max_relative_error : float
        A parameter whose standard error exceeds this fraction of its value is
        not identified.
    dead_time : bool
        Fit the dead-time voltage u_dt (else it is held at 0).
    delay : int
        Periods between a voltage's stamp and the period it is applied in: 0
        (the suite's convention: motor_sim stamps the voltage of the period
        that starts at the current's sample) or 1 (a drive that logs the
        reference it will apply next period). It cannot be told from the
        data in steady state, where it looks like an inductance.
    """

    rotation: float = math.pi / 2
    max_window_s: float = 0.05
    min_rotation: float = 0.2
    blocks: int = 10
    max_relative_error: float = 0.2
    dead_time: bool = True
    delay: int = 0
