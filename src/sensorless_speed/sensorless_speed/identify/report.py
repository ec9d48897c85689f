"""What an identification found and what determined each value: :class:`Identification`,
the windows, speeds and currents that carry a parameter (:func:`_points`), and the one
line that says why a parameter is refused (:func:`_reason`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .windows import _Windows


@dataclass
class Identification:
    """What :func:`identify` found.

    ``values`` holds every parameter that was identified or held (lambda_m,
    R, L_q, L_d, u_dt; u_dt is not a motor parameter and is not written),
    ``std_errors`` the standard errors of the identified ones, ``held`` the
    names held at a given value, ``refused`` the parameters not identified
    with the one-line reason, ``points`` for each identified parameter the
    operating points that determined it.
    """

    values: dict[str, float]
    std_errors: dict[str, float]
    held: dict[str, float]
    refused: dict[str, str]
    points: dict[str, str]
    windows: int
    delay: int
    rms_residual: float
    salient: bool
    notes: list[str] = field(default_factory=list)

    def dead_time_voltage(self, max_relative_error: float = 0.2) -> float | None:
        """The inverter's dead-time voltage u_dt [V] where it is determined (standard
        error within ``max_relative_error`` of a positive value), else None: what
        ``estimator.dead_time_voltage`` takes (flux_pll's compensation)."""
        u, se = self.values.get("u_dt", 0.0), self.std_errors.get("u_dt")
        if se is None or not u > 0.0 or se > max_relative_error * u:
            return None
        return u

    def motor_section(self, n_p: int, scaling: str | None = None) -> dict[str, float | int | str]:
        """The ``motor`` mapping of a params file: R, L or L_d/L_q, lambda_m, n_p."""
        out: dict[str, float | int | str] = {}
        v = self.values
        known = set(self.std_errors) | set(self.held)
        if "lambda_m" in known:
            out["lambda_m"] = v["lambda_m"]
        if "R" in known:
            out["R"] = v["R"]
        if "L_q" in known:
            if self.salient and "L_d" in known:
                out["L_d"] = v["L_d"]
                out["L_q"] = v["L_q"]
            else:
                out["L"] = v["L_q"]
        out["n_p"] = int(n_p)
        if scaling:
            out["scaling"] = scaling
        return out


def _reason(
    name: str,
    value: float = math.nan,
    se: float = math.nan,
    spread: float = 0.0,
    steady: bool = False,
) -> str:
    """Why ``name`` is not identified, and what would identify it (one line)."""
    if steady and name in ("L_q", "L_d"):
        return (
            f"{'L' if name == 'L_q' else name}: not identified from steady states alone (the "
            "transients, where the current's steps show it, were left out: their speed was "
            "not found); --use-truth with a recorded speed, or a recording with load steps "
            "at steady speed, identifies it"
        )
    fit = f" ({value:.3g} +- {se:.2g})" if math.isfinite(se) else ""
    if name == "R":
        return (
            f"R: not determined to 20 %{fit}: the resistive drop was not told from the "
            "inverter's dead-time voltage and the noise; a recording with two or more load "
            "levels identifies it"
        )
    if name == "L_q":
        return (
            f"L: not determined to 20 %{fit}: the current changed too little against the "
            "back-EMF; a load step or a speed step under load identifies it"
        )
    if name == "L_d":
        if not math.isfinite(se):
            return (
                f"L_d: not identified: i_d stayed near 0 (it spread over {spread:.2g} A); "
                "a recording with a d-axis current (MTPA under load, field weakening) separates "
                "L_d from L_q; L is L_q"
            )
        return (
            f"L_d: not determined to 20 %{fit}: i_d spread over {spread:.2g} A only; more "
            "load (MTPA) or field weakening separates L_d from L_q; L is L_q"
        )
    return "lambda_m: the voltage did not determine it: record the motor running at speed"


def _points(win: _Windows, jac_col: np.ndarray) -> str:
    """Where the sensitivity to one parameter lies: time spans, speed and current ranges."""
    n = len(win.a)
    w = jac_col[:n] ** 2
    w[:-1] += jac_col[n:] ** 2  # a window's angle step to its neighbour
    if not np.any(w > 0):
        return "-"
    order = np.argsort(w)[::-1]
    top = order[: np.searchsorted(np.cumsum(w[order]) / w.sum(), 0.8) + 1]
    top = np.sort(top)
    spans = []
    t = win.t_mid
    gap = 3 * float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    lo = hi = t[top[0]]
    for k in top[1:]:
        if t[k] - hi > gap:
            spans.append((lo, hi))
            lo = t[k]
        hi = t[k]
    spans.append((lo, hi))
    spans = sorted(spans, key=lambda s: s[1] - s[0], reverse=True)[:3]
    text = ", ".join(
        f"{a:.2f} s" if f"{a:.2f}" == f"{b:.2f}" else f"{a:.2f}-{b:.2f} s" for a, b in sorted(spans)
    )
    windows = "1 window" if len(top) == 1 else f"{len(top)} windows"
    speed = _span(win.speed[top], ".4g")
    current = _span(win.current[top], ".3g")
    return f"{text} ({windows}; electrical speed {speed} rad/s, mean |i| {current} A)"


def _span(x: np.ndarray, fmt: str) -> str:
    """'lo..hi' of x in format ``fmt``, one value where the two read the same."""
    lo, hi = format(float(x.min()), fmt), format(float(x.max()), fmt)
    return lo if lo == hi else f"{lo}..{hi}"
