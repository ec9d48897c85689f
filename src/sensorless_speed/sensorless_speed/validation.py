"""Offline validation of a recording, in chunks: estimates, truth, metrics, CSV, plot.

The samples of a recording go through one :class:`~.session.EstimationSession`
per method, as live, in chunks of :data:`~.columns.CHUNK` samples (the same
chunks whether the record is held in memory or streamed from a bag, so both
give the same numbers). What the metrics need after the last sample (omega_hat,
phi and optionally the variance of every sample, the truth) is kept in
:class:`~.columns.Columns`, spilled to a temporary folder for long records:
memory stays bounded whatever the record's length.

Truth matching (as the live node's reset rule splits runs): the truth's stamps
form runs too (a jump back by more than ``reset_jump_s`` starts one); when
there are as many truth runs as sample runs, run k of the samples is compared
with run k of the truth, else all samples with the whole truth as one timeline.
The truth is interpolated linearly onto the sample stamps (held beyond its
ends); a sample is "inside" when its stamp lies within its truth run's span.

Metrics (:func:`~.metrics.summarize_chunks`) are computed on each method's last
run (after its last reset), with the run's first sample as time origin, over
the samples inside the truth when there is one.

Angle error, for the methods that give the rotor's angle (``methods.METHODS[m]
.has_angle``) where the truth has a position: the estimate's electrical angle minus
n_p times the truth's mechanical position (interpolated like the speed, unwrapped
within each window), wrapped to (-180, 180] electrical degrees, so that the pole
pitch the estimate started in does not count; its RMS and worst absolute value
(``angle_error_rms_deg``, ``angle_error_max_deg``) over the samples from the first
settling on (the first set-point change plus the first segment's settling time),
None where there is no angle or no position.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .columns import CHUNK, Columns
from .methods import METHODS
from .metrics import summarize_chunks
from .params import EstimatorParams, MotorParams
from .session import EstimationSession

#: Truth points read at once when interpolating a chunk (more are split).
TRUTH_WINDOW = 4 * CHUNK


@dataclass
class TruthRun:
    """Rows [start, stop) of the truth columns: one run of its stamps."""

    start: int
    stop: int
    ns_min: int
    ns_max: int
    ordered: bool = True


class TruthStore:
    """Truth stamps [ns], speeds [rad/s] and positions [rad, NaN: none] as they come,
    split into runs."""

    def __init__(self, jump_ns: int, directory: str | Path | None = None):
        self.jump_ns = int(jump_ns)
        self.cols = Columns({"ns": np.int64, "w": np.float64, "theta": np.float64}, directory)
        #: a truth sample with a finite position has arrived
        self.has_position = False
        self.runs: list[TruthRun] = []
        self._last: int | None = None
        self._sorted: list[Columns] = []  # runs sorted in memory, closed with the store

    def __len__(self) -> int:
        return len(self.cols)

    def add(self, ns: np.ndarray, w: np.ndarray, theta: np.ndarray | None = None) -> None:
        ns = np.asarray(ns, dtype=np.int64)
        if ns.shape[0] == 0:
            return
        theta = np.full(ns.shape[0], np.nan) if theta is None else np.asarray(theta, float)
        self.has_position = self.has_position or bool(np.isfinite(theta).any())
        base = len(self.cols)
        self.cols.append(ns=ns, w=w, theta=theta)
        if self._last is None:
            cuts = [0, *(np.flatnonzero(np.diff(ns) < -self.jump_ns) + 1).tolist()]
        else:
            cuts = np.flatnonzero(np.diff(ns, prepend=self._last) < -self.jump_ns).tolist()
        bounds = sorted({0, *cuts, ns.shape[0]})
        for a, b in zip(bounds[:-1], bounds[1:]):
            part = ns[a:b]
            lo, hi = int(part.min()), int(part.max())
            ordered = b - a == 1 or bool(np.all(np.diff(part) >= 0))
            if a == 0 and cuts[:1] != [0]:  # continues the last run
                r = self.runs[-1]
                r.stop = base + b
                r.ordered = r.ordered and ordered and int(part[0]) >= self._last
                r.ns_min, r.ns_max = min(r.ns_min, lo), max(r.ns_max, hi)
            else:
                self.runs.append(TruthRun(base + a, base + b, lo, hi, ordered))
        self._last = int(ns[-1])

    def timelines(self, n_sample_runs: int) -> list[TruthRun]:
        """The truth runs to match run by run, or the whole truth as one run."""
        if len(self.runs) == n_sample_runs:
            return self.runs
        return [
            TruthRun(
                0,
                len(self.cols),
                min(r.ns_min for r in self.runs),
                max(r.ns_max for r in self.runs),
                len(self.runs) == 1 and self.runs[0].ordered,
            )
        ]

    def interpolator(
        self, run: TruthRun, t0_ns: int, column: str = "w"
    ) -> Callable[[np.ndarray], np.ndarray]:
        """omega(x_ns) of one run (or the position, ``column="theta"``, unwrapped within
        each window read): np.interp onto the run's stamps in stamp order."""
        cols, start, stop = self.cols, run.start, run.stop
        if not run.ordered:  # sorted in memory: the one case that holds a run whole
            part = cols.read(start, stop)
            order = np.argsort((part["ns"] - t0_ns) / 1e9, kind="stable")
            cols = Columns({"ns": np.int64, "w": np.float64, "theta": np.float64})
            cols.append(ns=part["ns"][order], w=part["w"][order], theta=part["theta"][order])
            start, stop = 0, len(cols)
            self._sorted.append(cols)
        n = stop - start

        def omega(x_ns: np.ndarray) -> np.ndarray:
            out = np.empty(x_ns.shape[0])
            if x_ns.shape[0] == 0:
                return out
            order = np.argsort(x_ns, kind="stable")
            xs = x_ns[order]
            todo = [(0, xs.shape[0])]
            while todo:
                a, b = todo.pop()
                lo = int(cols.search("ns", xs[a], "right", start, stop)) - 1
                hi = int(cols.search("ns", xs[b - 1], "left", start, stop))
                lo, hi = max(lo, 0), min(hi, n - 1)
                if hi - lo + 1 > TRUTH_WINDOW and b - a > 1:
                    m = (a + b) // 2
                    todo += [(a, m), (m, b)]
                    continue
                win = cols.read(start + lo, start + hi + 1)
                y = win[column]
                if column == "theta":
                    good = np.isfinite(y)
                    y = (
                        np.interp(
                            (win["ns"] - t0_ns) / 1e9,
                            (win["ns"][good] - t0_ns) / 1e9,
                            np.unwrap(y[good]),
                        )
                        if good.any()
                        else y
                    )
                out[order[a:b]] = np.interp((xs[a:b] - t0_ns) / 1e9, (win["ns"] - t0_ns) / 1e9, y)
            return out

        return omega

    def close(self) -> None:
        self.cols.close()
        for c in self._sorted:
            c.close()


@dataclass
class Validation:
    """The outcome of :func:`validate_stream`: rows of metrics and the per-sample columns.

    ``cols`` holds ``ns`` and per method ``w_<m>`` (omega_hat), ``phi_<m>`` and,
    with variances, ``var_<m>``; ``truth_cols`` ``omega`` (interpolated truth)
    and ``inside``, or None without truth. Call :meth:`close` when done.
    """

    methods: list[str]
    rows: list[dict]
    cols: Columns
    truth_cols: Columns | None
    t0_ns: int
    truth_span: tuple[int, int] | None
    variances: bool
    truth: TruthStore = field(repr=False)
    #: pole pairs (the truth's mechanical position times n_p is its electrical angle)
    n_p: int = 1

    @property
    def angle_methods(self) -> list[str]:
        """The methods whose angle error can be measured: they give an angle, and the
        truth has a position."""
        if self.truth_cols is None or "theta" not in self.truth_cols.dtypes:
            return []
        return [m for m in self.methods if METHODS[m].has_angle]

    def angle_error_deg(self, method: str, c: dict, tc: dict) -> np.ndarray:
        """Electrical angle error [deg] of ``method`` on a chunk (module docstring)."""
        e = c[f"th_{method}"] - self.n_p * tc["theta"]
        return np.degrees(np.angle(np.exp(1j * e)))

    @property
    def samples(self) -> int:
        return len(self.cols)

    def chunks(self, size: int = CHUNK) -> Iterator[tuple[np.ndarray, dict, np.ndarray | None]]:
        """(t [s from the first sample], columns, omega or None) in chunks."""
        for a, c in self.cols.chunks(size=size):
            om = None
            if self.truth_cols is not None:
                om = self.truth_cols.read(a, a + c["ns"].shape[0], ["omega"])["omega"]
            yield (c["ns"] - self.t0_ns) / 1e9, c, om

    def arrays(self) -> tuple[np.ndarray, dict, np.ndarray | None, dict]:
        """t, estimates per method, omega (or None) and variances per method (or {})."""
        c = self.cols.read()
        t = (c["ns"] - self.t0_ns) / 1e9
        est = {m: c[f"w_{m}"] for m in self.methods}
        var = {m: c[f"var_{m}"] for m in self.methods} if self.variances else {}
        om = None if self.truth_cols is None else self.truth_cols.read(names=["omega"])["omega"]
        return t, est, om, var

    def write_csv(self, path: str | Path) -> int:
        """One row per sample: t, omega (empty outside the truth's span), omega_hat_<m>,
        variance_<m> (empty without variances), then angle_error_<m> [deg electrical]
        for the methods with an angle where the truth has a position (empty outside
        the truth); returns the number of rows."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        head = ["t", "omega"]
        for m in self.methods:
            head += [f"omega_hat_{m}", f"variance_{m}"]
        angled = self.angle_methods
        head += [f"angle_error_{m}" for m in angled]
        with open(path, "w") as f:
            f.write(",".join(head) + "\n")
            for a, c in self.cols.chunks():
                t = (c["ns"] - self.t0_ns) / 1e9
                if self.truth_cols is None:
                    om = np.full(t.shape, np.nan)
                else:
                    tc = self.truth_cols.read(a, a + t.shape[0])
                    lo, hi = self.truth_span
                    om = np.where((c["ns"] >= lo) & (c["ns"] <= hi), tc["omega"], np.nan)
                cols = [t, om]
                for m in self.methods:
                    var = c[f"var_{m}"] if self.variances else np.full(t.shape, np.nan)
                    cols += [c[f"w_{m}"], var]
                for m in angled:
                    cols.append(np.where(tc["inside"], self.angle_error_deg(m, c, tc), np.nan))
                text = [np.where(np.isnan(x), "", np.char.mod("%.17g", x)).tolist() for x in cols]
                f.write("".join(",".join(r) + "\n" for r in zip(*text)))
        return self.samples

    def plot(self, path: str | Path, title: str = "", points: int = 20000) -> Path:
        """The estimates (and truth and error) over time, min/max-decimated to ``points``."""
        from .plots import plot_estimates

        n = self.samples
        if n <= points:
            t, est, om, _ = self.arrays()
            return plot_estimates(path, t, est, om, title=title)
        # each bucket keeps the samples where a series (or its error) peaks
        size = -(-n // (points // (2 + 4 * len(self.methods))))
        ts, oms = [], []
        series: dict[str, list] = {m: [] for m in self.methods}
        for t, c, om in self.chunks(size=size * 64):
            for a in range(0, t.shape[0], size):
                sl = slice(a, a + size)
                picks = []
                for m in self.methods:
                    w = c[f"w_{m}"][sl]
                    picks += [np.argmin(w), np.argmax(w)]
                    if om is not None:
                        e = om[sl] - w
                        picks += [np.argmin(e), np.argmax(e), np.argmin(om[sl]), np.argmax(om[sl])]
                k = np.unique(picks)
                ts.append(t[sl][k])
                if om is not None:
                    oms.append(om[sl][k])
                for m in self.methods:
                    series[m].append(c[f"w_{m}"][sl][k])
        t = np.concatenate(ts)
        est = {m: np.concatenate(v) for m, v in series.items()}
        om = np.concatenate(oms) if oms else None
        return plot_estimates(path, t, est, om, title=title, max_points=t.shape[0])

    def tail_noise(self, method: str, seconds: float = 2.0) -> float | None:
        """Standard deviation of omega - omega_hat over the record's last ``seconds``."""
        if self.truth_cols is None:
            return None
        t_last = (int(self.cols.read(self.samples - 1, None, ["ns"])["ns"][0]) - self.t0_ns) / 1e9
        acc = np.zeros(3)  # count, sum, sum of squares (around the first pass's mean)
        for t, c, om in self.chunks():
            e = (om - c[f"w_{method}"])[t >= t_last - seconds]
            acc[:2] += (e.shape[0], np.sum(e))
        mean = acc[1] / acc[0]
        for t, c, om in self.chunks():
            e = (om - c[f"w_{method}"])[t >= t_last - seconds] - mean
            acc[2] += np.sum(np.square(e))  # not a BLAS dot: same bits in every process
        return float(np.sqrt(acc[2] / acc[0]))

    def close(self) -> None:
        self.cols.close()
        if self.truth_cols is not None:
            self.truth_cols.close()
        self.truth.close()


def _rechunk(items: Iterable[tuple], size: int) -> Iterator[tuple]:
    """The items with their sample chunks cut to ``size`` samples (truth passes as is)."""
    buf: deque[tuple[np.ndarray, np.ndarray, np.ndarray]] = deque()
    held = 0
    for item in items:
        if item[0] != "samples":
            yield item
            continue
        _, ns, i_ab, v_ab = item
        part = (np.asarray(ns, np.int64), np.asarray(i_ab, float), np.asarray(v_ab, float))
        buf.append(part)
        held += part[0].shape[0]
        while held >= size:
            yield ("samples", *_take(buf, size))
            held -= size
    if held:
        yield ("samples", *_take(buf, held))


def _take(buf: deque, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The first ``size`` samples of the buffered parts, removed from it."""
    parts = []
    while size:
        ns, i_ab, v_ab = buf[0]
        if ns.shape[0] <= size:
            parts.append(buf.popleft())
            size -= ns.shape[0]
        else:
            parts.append((ns[:size], i_ab[:size], v_ab[:size]))
            buf[0] = (ns[size:], i_ab[size:], v_ab[size:])
            size = 0
    if len(parts) == 1:
        return parts[0]
    return tuple(np.concatenate(x) for x in zip(*parts))


def validate_stream(
    items: Iterable[tuple],
    motor: MotorParams,
    params: EstimatorParams,
    methods: list[str],
    change_times: list[float] | None = None,
    *,
    reset_jump_s: float = 0.5,
    variances: bool = False,
    directory: str | Path | None = None,
    progress: Callable[[int], None] | None = None,
) -> Validation:
    """Run each method over a recording given as chunks; metrics rows and columns.

    ``items`` yields ``("samples", ns, i_ab, v_ab)`` and ``("truth", ns,
    omega)`` tuples in any interleaving (stamps in integer ns). ``directory``
    spills the per-sample columns there (bounded memory); None keeps them in
    memory. Raises ValueError when there are no samples.
    """
    jump_ns = int(reset_jump_s * 1e9)
    sessions = {
        m: EstimationSession(motor, params.with_method(m), reset_jump_s=reset_jump_s)
        for m in methods
    }
    for s in sessions.values():
        s.estimator.track_variance = variances
    dtypes: dict[str, type] = {"ns": np.int64}
    for m in methods:
        dtypes[f"w_{m}"] = dtypes[f"phi_{m}"] = np.float64
        if variances:
            dtypes[f"var_{m}"] = np.float64
        if METHODS[m].has_angle:
            dtypes[f"th_{m}"] = np.float64
    cols = Columns(dtypes, directory)
    truth = TruthStore(jump_ns, directory)
    cpu = dict.fromkeys(methods, 0.0)
    try:
        for item in _rechunk(items, CHUNK):
            if item[0] == "truth":
                truth.add(item[1], item[2], item[3] if len(item) > 3 else None)
                continue
            _, ns, i_ab, v_ab = item
            row: dict[str, np.ndarray] = {"ns": ns}
            for m, s in sessions.items():
                c0 = time.perf_counter()
                b = s.process(ns, i_ab, v_ab).batch
                cpu[m] += time.perf_counter() - c0
                row[f"w_{m}"], row[f"phi_{m}"] = b.omega_hat, b.phi
                if variances:
                    row[f"var_{m}"] = b.variance_series
                if METHODS[m].has_angle:
                    row[f"th_{m}"] = b.angle
            cols.append(**row)
            if progress is not None:
                progress(len(cols))
        if len(cols) == 0:
            raise ValueError("no samples")
    except BaseException:
        cols.close()
        truth.close()
        raise
    t0_ns = int(cols.read(0, 1, ["ns"])["ns"][0])
    truth_cols, span = _truth_on(cols, truth, sessions[methods[0]], t0_ns, directory)
    out = Validation(methods, [], cols, truth_cols, t0_ns, span, variances, truth, motor.n_p)
    for m, s in sessions.items():
        starts = [0, *s.reset_at]
        metrics = summarize_chunks(lambda m=m, a=starts[-1]: _run_chunks(out, m, a), change_times)
        row = {"method": m, **metrics.as_dict()}
        first = (sorted(change_times)[0] if change_times else 0.0) + (
            (metrics.settling_times_s or [None])[0] or 0.0
        )
        row["angle_error_rms_deg"], row["angle_error_max_deg"] = _angle_errors(
            out, m, starts[-1], first
        )
        row.update(
            {
                "samples": len(cols),
                "samples_rejected": s.samples_rejected,
                "stamps_outlier": s.stamps_outlier,
                "resets": s.resets,
                "runs": len(starts),
                "estimate_s": cpu[m],
            }
        )
        out.rows.append(row)
    return out


def _truth_on(cols: Columns, truth: TruthStore, session, t0_ns: int, directory):
    """Columns omega/inside of the truth on every sample, and the truth's span; or None."""
    if len(truth) < 2:
        return None, None
    starts = [0, *session.reset_at]
    runs = truth.timelines(len(starts))
    if len(runs) == 1:
        starts = [0]
    bounds = [*starts, len(cols)]
    dtypes = {"omega": np.float64, "inside": np.bool_}
    if truth.has_position:
        dtypes["theta"] = np.float64
    out = Columns(dtypes, directory)
    for k, run in enumerate(runs):
        omega = truth.interpolator(run, t0_ns)
        theta = truth.interpolator(run, t0_ns, "theta") if truth.has_position else None
        for _a, c in cols.chunks(bounds[k], bounds[k + 1], names=["ns"]):
            ns = c["ns"]
            more = {} if theta is None else {"theta": theta(ns)}
            out.append(omega=omega(ns), inside=(ns >= run.ns_min) & (ns <= run.ns_max), **more)
    span = (min(r.ns_min for r in truth.runs), max(r.ns_max for r in truth.runs))
    return out, span


def _angle_errors(v: Validation, method: str, start: int, first_s: float):
    """(RMS, worst) electrical angle error [deg] of ``method``'s last run from ``first_s``
    [s from the run's first sample] on, inside the truth; (None, None) without an angle
    or a position."""
    if method not in v.angle_methods:
        return None, None
    ns0 = None
    n, sq, worst = 0, 0.0, 0.0
    for a, c in v.cols.chunks(start, names=["ns", f"th_{method}"]):
        if ns0 is None:
            ns0 = int(c["ns"][0])
        tc = v.truth_cols.read(a, a + c["ns"].shape[0])
        e = v.angle_error_deg(method, c, tc)
        keep = tc["inside"] & ((c["ns"] - ns0) / 1e9 >= first_s) & np.isfinite(e)
        e = e[keep]
        n += e.shape[0]
        sq += float(np.sum(np.square(e)))
        worst = max(worst, float(np.max(np.abs(e)))) if e.shape[0] else worst
    if n == 0:
        return None, None
    return float(np.sqrt(sq / n)), worst


def _run_chunks(v: Validation, method: str, start: int):
    """Chunks (t, omega_hat, omega, phi) of one method's last run, from ``start``."""
    ns0 = None
    names = ["ns", f"w_{method}", f"phi_{method}"]
    for a, c in v.cols.chunks(start, names=names):
        ns = c["ns"]
        if ns0 is None:
            ns0 = int(ns[0])
        t = (ns - ns0) / 1e9
        w, phi = c[f"w_{method}"], c[f"phi_{method}"]
        if v.truth_cols is None:
            yield t, w, None, phi
            continue
        tc = v.truth_cols.read(a, a + ns.shape[0])
        keep = tc["inside"]
        yield t[keep], w[keep], tc["omega"][keep], phi[keep]
