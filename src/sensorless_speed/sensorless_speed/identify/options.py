"""What motor identification fits and how it is asked: the parameters, their units,
the options (:class:`IdentifyOptions`) and the error it raises.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: The fitted quantities: written to the params file (u_dt as
#: estimator.dead_time_voltage, where it is determined). The last two are the rates at
#: which lambda_m and R drift over the record (a warming motor, ``IdentifyOptions.drift``;
#: held at 0 otherwise): lambda_m and R are then their values at the record's end.
PARAMETERS = (
    "lambda_m",
    "R",
    "L_q",
    "L_d",
    "u_dt",
    "offset_alpha",
    "offset_beta",
    "lambda_m_rate",
    "R_rate",
)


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
    "lambda_m_rate": "Wb/s",
    "R_rate": "ohm/s",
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
    drift : bool
        Fit lambda_m and R as straight lines in time, lambda_m(t) = lambda_m +
        lambda_m_rate (t - t_end), R(t) likewise, t_end the record's last
        sample (a motor warming while it was recorded: online identification);
        else both are constant.
    """

    rotation: float = math.pi / 2
    max_window_s: float = 0.05
    min_rotation: float = 0.2
    blocks: int = 10
    max_relative_error: float = 0.2
    dead_time: bool = True
    delay: int = 0
    drift: bool = False
