"""Figures of merit of a speed estimate against the truth.

Conventions (used by the demo, speed_validate and the README tables):

- error = omega - omega_hat [rad/s, mechanical];
- "final" = mean over the last ``window`` seconds (1 s) of the record;
- RMS error over the whole record, start-up included;
- settling time: for each segment between set-point changes, the time from
  the change until omega_hat stays inside +-2 % of its own final value in that
  segment (so a biased estimate can settle; its bias is the final error).
  The run's settling time is the longest over the segments; None when the
  estimate leaves the band within the last window of a segment (a segment
  shorter than two windows is judged over its second half);
- excitation: mean of phi^2 over the record (the integral condition (36)
  divided by t), and over the final window.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass
class Metrics:
    """Summary of one estimate over one record (fields None when truth is absent)."""

    samples: int
    omega_true_final: float | None
    omega_hat_final: float
    final_error: float | None
    rms_error: float | None
    settling_time_s: float | None
    settling_times_s: list[float | None]
    excitation: float
    excitation_final: float

    def as_dict(self) -> dict:
        return asdict(self)


def final_mean(t: np.ndarray, x: np.ndarray, window: float = 1.0) -> float:
    """Mean of x over the last ``window`` seconds (at least the last sample)."""
    t = np.asarray(t)
    if t.shape[0] == 0:
        return float("nan")
    sel = t >= t[-1] - window
    return float(np.mean(np.asarray(x)[sel]))


def settling_times(
    t: np.ndarray,
    omega_hat: np.ndarray,
    change_times: list[float] | None = None,
    band: float = 0.02,
    window: float = 1.0,
) -> list[float | None]:
    """Settling time after each set-point change [s] (module docstring)."""
    t = np.asarray(t)
    omega_hat = np.asarray(omega_hat)
    if t.shape[0] == 0:
        return []
    changes = sorted(c for c in (change_times or [t[0]]) if t[0] <= c <= t[-1]) or [t[0]]
    out: list[float | None] = []
    bounds = [*changes, np.inf]
    for c0, c1 in zip(bounds[:-1], bounds[1:]):
        seg = np.flatnonzero((t >= c0) & (t < c1))
        if seg.shape[0] == 0:
            out.append(None)
            continue
        ts, xs = t[seg], omega_hat[seg]
        # segments shorter than two windows (the FOC scenarios change every
        # second) are judged over their second half
        win = min(window, 0.5 * (ts[-1] - ts[0]))
        final = final_mean(ts, xs, win)
        outside = np.abs(xs - final) > band * abs(final)
        if not outside.any():
            out.append(0.0)
        else:
            last = np.flatnonzero(outside)[-1]
            if last == ts.shape[0] - 1 or ts[last + 1] > ts[-1] - win:
                out.append(None)  # not shown to stay in the band for a window
            else:
                out.append(float(ts[last + 1] - c0))
    return out


def summarize(
    t: np.ndarray,
    omega_hat: np.ndarray,
    omega: np.ndarray | None = None,
    phi: np.ndarray | None = None,
    change_times: list[float] | None = None,
    window: float = 1.0,
) -> Metrics:
    """All metrics of one estimate; ``omega`` (truth) and ``phi`` are optional."""
    t = np.asarray(t, dtype=float)
    omega_hat = np.asarray(omega_hat, dtype=float)
    st = settling_times(t, omega_hat, change_times, window=window)
    if any(s is None for s in st) or not st:
        settle = None
    else:
        settle = float(max(st))
    w_hat_f = final_mean(t, omega_hat, window)
    if omega is not None:
        omega = np.asarray(omega, dtype=float)
        err = omega - omega_hat
        w_f = final_mean(t, omega, window)
        final_error = w_f - w_hat_f
        rms = float(np.sqrt(np.mean(err**2)))
    else:
        w_f = final_error = rms = None
    phi2 = np.zeros_like(t) if phi is None else np.asarray(phi, dtype=float) ** 2
    return Metrics(
        samples=int(t.shape[0]),
        omega_true_final=w_f,
        omega_hat_final=w_hat_f,
        final_error=final_error,
        rms_error=rms,
        settling_time_s=settle,
        settling_times_s=st,
        excitation=float(np.mean(phi2)) if t.shape[0] else 0.0,
        excitation_final=final_mean(t, phi2, window) if t.shape[0] else 0.0,
    )


def _fmt(value: float | None, spec: str) -> str:
    return "n/a" if value is None else format(value, spec)


#: Columns of the standard results table: (header, key, format spec or None).
TABLE_COLUMNS = (
    ("samples", "samples", None),
    ("omega final", "omega_true_final", ".4f"),
    ("omega_hat final", "omega_hat_final", ".4f"),
    ("final error", "final_error", ".3g"),
    ("RMS error", "rms_error", ".3g"),
    ("settling [s]", "settling_time_s", ".2f"),
)


def format_table(rows: list[dict], first: str = "method", columns=TABLE_COLUMNS) -> str:
    """Markdown table of metrics rows (dicts with the fields of :class:`Metrics`).

    ``first`` names the leading column(s) already in each row (comma-separated);
    ``columns`` the others as (header, key, format spec or None for str).
    """
    lead = first.split(",")
    head = [*lead, *(c[0] for c in columns)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [str(r[k]) for k in lead] + [
            str(r[key]) if spec is None else _fmt(r[key], spec) for _, key, spec in columns
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
