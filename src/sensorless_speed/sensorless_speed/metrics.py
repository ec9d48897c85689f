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

from collections.abc import Callable, Iterable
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


def _integral(t: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Trapezoidal running integral of w over t, 0 at t[0] (non-finite w taken as 0)."""
    w = np.where(np.isfinite(w), w, 0.0)
    return np.concatenate(([0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t))))


def electrical_period(t: np.ndarray, omega: np.ndarray, n_p: int) -> np.ndarray:
    """The time the rotor takes to turn one electrical revolution around each sample [s].

    t+ - t- where the rotor's angle (the trapezoidal integral of |omega|) is half
    an electrical revolution, pi / n_p, past and before its angle at the sample:
    the period of every ripple locked to the rotor's angle (an offset's torque at
    the electrical frequency, dead time at six times it) even where the ripple
    makes the instantaneous 2 pi / (n_p |omega|) swing. inf where the revolution
    leaves the record or the rotor stands still. ``t`` increasing [s].
    """
    t = np.asarray(t, dtype=float)
    angle = _integral(t, np.abs(np.asarray(omega, dtype=float)))
    half = np.pi / n_p
    with np.errstate(invalid="ignore"):
        period = np.interp(angle + half, angle, t) - np.interp(angle - half, angle, t)
    period[(angle + half > angle[-1]) | (angle - half < 0.0) | ~(period > 0.0)] = np.inf
    return period


def period_mean(t: np.ndarray, omega: np.ndarray, n_p: int) -> np.ndarray:
    """The truth's mean over one electrical period centred on each sample [rad/s].

    (I(t + P/2) - I(t - P/2)) / P with I the trapezoidal integral of omega and P
    the time of one electrical revolution around the sample
    (:func:`electrical_period`): the speed a drive means, without the ripple
    that a sensor offset (at the electrical frequency) or dead time (at six
    times it) puts on a light rotor, which no estimator of a bandwidth below
    the electrical frequency follows. The interval is centred in time, so a
    straight line comes out exact; its length is one period of the ripple, so
    a ripple locked to the angle comes out nulled, also where it is large (a
    period from the instantaneous speed, 2 pi / (n_p |omega(t)|), is off by the
    ripple itself and leaves W a^2 sin^2 of a rotor turning at
    W (1 + a sin): a bias and a second harmonic, 0.7 % at a = 12 %). NaN
    where the period leaves the record, the rotor stands still, or the period
    spans a sample that is not finite (the others keep their means).
    """
    t = np.asarray(t, dtype=float)
    w = np.asarray(omega, dtype=float)
    bad = ~np.isfinite(w)
    integral = _integral(t, w)
    n_bad = np.concatenate(([0.0], np.cumsum(bad[1:] | bad[:-1])))  # steps touching one
    half = 0.5 * electrical_period(t, w, n_p)
    with np.errstate(divide="ignore", invalid="ignore"):
        lo, hi = t - half, t + half
        out = (np.interp(hi, t, integral) - np.interp(lo, t, integral)) / (hi - lo)
        spans_bad = np.interp(hi, t, n_bad) - np.interp(lo, t, n_bad) > 0.0
    out[~((lo >= t[0]) & (hi <= t[-1]) & np.isfinite(half)) | spans_bad] = np.nan
    return out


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


#: One chunk of a record: t [s], omega_hat, omega (or None) and phi (or None).
Chunk = tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]


def summarize_chunks(
    passes: Callable[[], Iterable[Chunk]],
    change_times: list[float] | None = None,
    window: float = 1.0,
    band: float = 0.02,
) -> Metrics:
    """:func:`summarize` of a record too long for memory, read in chunks.

    ``passes()`` returns a fresh iterator over the record's chunks in order
    (it is called four times: totals, then the final window and the segments'
    ends, then each segment's final mean, then the band check). The result
    equals :func:`summarize` on the concatenated record up to the rounding of
    the sums (chunked instead of pairwise).
    """
    # pass 1: count, first and last time, totals
    n, t_first, t_last = 0, None, None
    err2 = phi2 = 0.0
    has_truth = False
    for t, w_hat, omega, phi in passes():
        if t.shape[0] == 0:
            continue
        if t_first is None:
            t_first = float(t[0])
        t_last = float(t[-1])
        n += t.shape[0]
        if omega is not None:
            has_truth = True
            e = omega - w_hat
            err2 += _sum_squares(e)
        if phi is not None:
            phi2 += _sum_squares(phi)
    if n == 0:
        return summarize(np.zeros(0), np.zeros(0), None if not has_truth else np.zeros(0))
    changes = sorted(c for c in (change_times or [t_first]) if t_first <= c <= t_last) or [t_first]
    bounds = np.array([*changes, np.inf])
    k_seg = len(changes)
    # pass 2: sums over the final window; each segment's first and last time
    fin = np.zeros(4)  # count, sum omega_hat, sum omega, sum phi^2
    seg_first = np.full(k_seg, np.nan)
    seg_last = np.full(k_seg, np.nan)
    for t, w_hat, omega, phi in passes():
        sel = t >= t_last - window
        fin += (
            np.count_nonzero(sel),
            np.sum(w_hat[sel]),
            np.sum(omega[sel]) if omega is not None else 0.0,
            _sum_squares(phi[sel]) if phi is not None else 0.0,
        )
        for k, idx in _segments(t, bounds):
            if np.isnan(seg_first[k]):
                seg_first[k] = t[idx[0]]
            seg_last[k] = t[idx[-1]]
    win = np.minimum(window, 0.5 * (seg_last - seg_first))
    # pass 3: each segment's final mean (over its last ``win`` seconds)
    seg_sum = np.zeros(k_seg)
    seg_n = np.zeros(k_seg)
    for t, w_hat, _omega, _phi in passes():
        for k, idx in _segments(t, bounds):
            x = w_hat[idx][t[idx] >= seg_last[k] - win[k]]
            seg_sum[k] += np.sum(x)
            seg_n[k] += x.shape[0]
    with np.errstate(invalid="ignore", divide="ignore"):
        final = seg_sum / seg_n
    # pass 4: the last sample outside the band, and the time of the sample after it
    seen_out = np.zeros(k_seg, dtype=bool)
    after = np.full(k_seg, np.nan)  # NaN: nothing yet after the last outside sample
    for t, w_hat, _omega, _phi in passes():
        for k, idx in _segments(t, bounds):
            xs = w_hat[idx]
            outside = np.abs(xs - final[k]) > band * abs(final[k])
            if outside.any():
                last = int(np.flatnonzero(outside)[-1])
                seen_out[k] = True
                after[k] = t[idx[last + 1]] if last + 1 < idx.shape[0] else np.nan
            elif seen_out[k] and np.isnan(after[k]):
                after[k] = t[idx[0]]
    st: list[float | None] = []
    for k in range(k_seg):
        if np.isnan(seg_first[k]):
            st.append(None)
        elif not seen_out[k]:
            st.append(0.0)
        elif np.isnan(after[k]) or after[k] > seg_last[k] - win[k]:
            st.append(None)
        else:
            st.append(float(after[k] - changes[k]))
    settle = None if not st or any(s is None for s in st) else float(max(st))
    w_hat_f = float(fin[1] / fin[0])
    w_f = float(fin[2] / fin[0]) if has_truth else None
    return Metrics(
        samples=n,
        omega_true_final=w_f,
        omega_hat_final=w_hat_f,
        final_error=None if w_f is None else w_f - w_hat_f,
        rms_error=float(np.sqrt(err2 / n)) if has_truth else None,
        settling_time_s=settle,
        settling_times_s=st,
        excitation=phi2 / n,
        excitation_final=float(fin[3] / fin[0]),
    )


def _segments(t: np.ndarray, bounds: np.ndarray):
    """(segment k, indices into t) of the samples in [bounds[k], bounds[k+1])."""
    k = np.searchsorted(bounds, t, side="right") - 1
    valid = k >= 0
    for seg in np.unique(k[valid]).tolist():
        yield seg, np.flatnonzero(k == seg)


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


def _sum_squares(x: np.ndarray) -> float:
    """sum(x^2) by numpy's pairwise summation: the same bits in every process (a BLAS dot
    sums in an order that depends on its thread count, which dask's workers set to 1)."""
    return float(np.sum(np.square(x)))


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


def window_errors(t, w_hat, omega, windows, floor: float = 0.0, n_p: int | None = None) -> dict:
    """Largest |omega_hat - omega| / max(|omega|, floor) over each window
    ((label, start [s], end [s] or None), as ``cases.CASE_WINDOWS`` holds them).

    With ``n_p``: against the truth's mean over one electrical period
    (:func:`sensorless_speed.metrics.period_mean`, without the ripple the rotor
    itself makes), on the samples whose period lies inside the window (NaN for a
    window without one: near zero speed the period is longer than the window).
    """
    ref = omega
    if n_p is not None:
        ref = period_mean(t, omega, n_p)
        half = 0.5 * electrical_period(t, omega, n_p)
    out = {}
    for label, lo, hi in windows:
        hi = t[-1] if hi is None else hi
        sel = (t >= lo) & (t <= hi)
        if n_p is not None:
            sel &= (t - half >= lo) & (t + half <= hi) & np.isfinite(ref)
        den = np.maximum(np.abs(omega[sel]), floor)
        err = np.abs(w_hat[sel] - ref[sel]) / den
        out[label] = float(np.max(err)) if err.size else float("nan")
    return out


#: The angle-error table's columns (speed_validate prints it where a method has an angle).
ANGLE_COLUMNS = (
    ("angle error RMS [deg el.]", "angle_error_rms_deg", ".2f"),
    ("angle error worst [deg el.]", "angle_error_max_deg", ".2f"),
)


def angle_table(rows: list[dict], first: str = "method") -> str | None:
    """The rows that have an angle error, as a table; None when none has one."""
    have = [r for r in rows if r.get("angle_error_rms_deg") is not None]
    return format_table(have, first=first, columns=ANGLE_COLUMNS) if have else None
