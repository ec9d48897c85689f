"""An identification as a params file: what motor_identify writes and speed_estimator's
``~/save_model`` writes, one format that speed_estimator and speed_validate read.
"""

from __future__ import annotations

import yaml

from ..params import MotorParams
from .report import Identification


def format_value(value: float) -> str:
    """Six significant digits: an identified value's standard error is far above that."""
    return f"{value:.6g}"


def missing_lines(section: dict) -> list[str]:
    """A line for each parameter the estimators need that the written section lacks."""
    defaults = MotorParams()
    need = {"R": defaults.R, "lambda_m": defaults.lambda_m}
    out = [
        f"{name} is not in the file: speed_estimator would take its default {value:g}; "
        "give it in --params (it is then held and written)"
        for name, value in need.items()
        if name not in section
    ]
    if not ({"L", "L_q"} & set(section)):
        out.append(
            f"L is not in the file: speed_estimator would take its default {defaults.L:g}; "
            "give it in --params (it is then held and written)"
        )
    return out


def params_text(result: Identification, n_p: int, scaling: str | None, header: list[str]) -> str:
    """The params file: comments (how it was made, what is missing), then the motor section
    and, where the recording determines it, the inverter's dead-time voltage."""
    motor = result.motor_section(n_p, scaling)
    motor = {k: (float(format_value(v)) if isinstance(v, float) else v) for k, v in motor.items()}
    section: dict = {"motor": motor}
    u_dt = result.dead_time_voltage()
    if u_dt is not None:
        # the inverter's, not the motor's: flux_pll and hybrid take it out of the voltage
        section["estimator"] = {"dead_time_voltage": float(format_value(u_dt))}
    doc = {"speed_estimator": {"ros__parameters": section}}
    comments = [f"# {line}" for line in header]
    comments += [f"# {line}" for line in result.refused.values()]
    comments += [f"# {line}" for line in missing_lines(motor)]
    return "\n".join(comments) + "\n" + yaml.safe_dump(doc, sort_keys=False)
