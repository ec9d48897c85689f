"""Identification while the drive runs: the latest samples kept, fitted in the background,
the model handed to the estimator parameter by parameter once it is determined.

:class:`OnlineIdentifier` keeps the last ``window_s`` seconds of accepted samples (a ring
of arrays, no copy per sample), starts a fit of them every ``period_s`` seconds on an
executor (a process for a live node, so that the fit never holds the estimator's
interpreter; None: at once, in the caller, for tests and offline use) and keeps the
newest :class:`~sensorless_speed.identify.Identification`. :meth:`OnlineIdentifier.model`
is the configured motor with every parameter the newest fit determined in its place, and
the configured value of every parameter it does not determine (a parameter determined
once and refused later goes back: the newest fit is the one that counts). The fit is
:func:`~sensorless_speed.identify.identify_recording` on the window, the speed from the
parameter-free estimate (n_p only).
"""

from __future__ import annotations

import math
from concurrent.futures import Executor, Future
from dataclasses import dataclass, replace

import numpy as np

from ..params import MotorParams, ParameterError
from .fit import identify_recording
from .options import IdentificationError, IdentifyOptions
from .report import Identification


@dataclass(frozen=True, kw_only=True)
class OnlineOptions:
    """Settings of :class:`OnlineIdentifier`.

    Attributes
    ----------
    window_s : float
        The samples a fit sees: the last this many seconds [s].
    period_s : float
        A fit starts this often [s] (when the previous one has finished).
    min_span_s : float
        No fit before the window holds this long a record [s].
    drift : bool
        Fit lambda_m and R as drifting over the window (``IdentifyOptions.drift``), and
        hand over their values at its end: a warming motor's.
    """

    window_s: float = 10.0
    period_s: float = 2.0
    min_span_s: float = 2.0
    drift: bool = True

    def __post_init__(self) -> None:
        for key in ("window_s", "period_s", "min_span_s"):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and value > 0 and np.isfinite(value)):
                raise ParameterError(f"identify.{key} must be a positive number, got {value!r}")
        if self.min_span_s > self.window_s:
            raise ParameterError(
                f"identify.min_span_s ({self.min_span_s:g} s) exceeds identify.window_s "
                f"({self.window_s:g} s)"
            )


def _fit(
    t: np.ndarray, i_ab: np.ndarray, v_ab: np.ndarray, n_p: int, drift: bool = False
) -> Identification | str:
    """One fit (module level, so that a process executor can run it): the result, or the
    line that says why the window identifies nothing.

    With ``drift`` the window is fitted with lambda_m and R drifting only where it
    identifies lambda_m with them constant, and that fit is kept where it agrees with
    the constant one (:func:`_agree`): the rates' freedom must not make a window
    that shows nothing seem to show something (a 0.3-s window: R 56 ohm, lambda_m 26 %
    low, accepted). (Holding each rate that is within 3 standard errors of none was
    tried: R's drift, the harder to see, was held where it was there, and lambda_m took
    it: the warming IPM's fits within 0.5 % 19 of 25 for 23.)
    """
    try:
        constant = identify_recording(t, i_ab, v_ab, n_p)
    except IdentificationError as exc:
        return str(exc)
    if not drift:
        return constant
    try:
        drifting = identify_recording(t, i_ab, v_ab, n_p, options=IdentifyOptions(drift=True))
    except IdentificationError:
        return constant
    return drifting if _agree(constant, drifting) else constant


def _agree(constant: Identification, drifting: Identification) -> bool:
    """The drifting fit extends the constant one: it determines every motor parameter
    the constant one does, and the inverter's dead-time voltage, which no temperature
    moves, within 3 combined standard errors of the constant fit's. (A window of a cold
    motor whose drifting fit fell into another minimum: R twice the motor's with a
    standard error of 10 %, u_dt 0.01 V for 4.3, L_q negative.)"""
    for name in ("lambda_m", "R", "L_q", "L_d"):
        if name in constant.std_errors and name not in drifting.std_errors:
            return False
    if "u_dt" in constant.std_errors and "u_dt" in drifting.std_errors:
        gap = abs(drifting.values["u_dt"] - constant.values["u_dt"])
        if gap > 3.0 * math.hypot(constant.std_errors["u_dt"], drifting.std_errors["u_dt"]):
            return False
    return True


class OnlineIdentifier:
    """The latest window of samples, its fits, and the model they give (module docstring)."""

    def __init__(
        self,
        motor: MotorParams,
        options: OnlineOptions = OnlineOptions(),
        executor: Executor | None = None,
    ):
        self.configured = motor
        self.options = options
        self.executor = executor
        # a ring of arrays: the window is [_start, _end) of the buffers, which grow by
        # doubling and are compacted when the end reaches them (amortised O(1) a sample)
        self._bt = np.empty(1024)
        self._biv = np.empty((1024, 4))
        self._start = 0
        self._end = 0
        self._pending: Future | None = None
        self._next_start: float | None = None
        #: The newest fit's result (None before the first has finished).
        self.result: Identification | None = None
        #: Why the newest fit gave nothing ("" when it gave a result or none ran yet).
        self.failure = ""
        #: Fits finished so far.
        self.fits = 0
        #: The first and last stamps of the newest result's window [s].
        self.result_window: tuple[float, float] | None = None
        self._started: tuple[float, float] | None = None

    # -- samples ---------------------------------------------------------------
    def clear(self) -> None:
        """Forget the window (a new run: the stamps started again); the result stays."""
        self._start = self._end = 0
        self._next_start = None

    def add(self, t: np.ndarray, i_ab: np.ndarray, v_ab: np.ndarray) -> None:
        """Append accepted samples (stamps increasing) and forget what left the window; a
        stamp at or before the newest one starts a new window (a new run)."""
        t = np.asarray(t, float)
        n = t.size
        if n == 0:
            return
        if self._end > self._start and not t[0] > self._bt[self._end - 1]:
            self.clear()
        if self._end + n > self._bt.size:
            held = self._end - self._start
            size = self._bt.size
            while held + n > size // 2:  # half the buffer free after the compaction
                size *= 2
            bt, biv = np.empty(size), np.empty((size, 4))
            bt[:held] = self._bt[self._start : self._end]
            biv[:held] = self._biv[self._start : self._end]
            self._bt, self._biv, self._start, self._end = bt, biv, 0, held
        e = self._end
        self._bt[e : e + n] = t
        self._biv[e : e + n, :2] = i_ab
        self._biv[e : e + n, 2:] = v_ab
        self._end = e + n
        oldest = self._bt[self._end - 1] - self.options.window_s
        self._start += int(np.searchsorted(self._bt[self._start : self._end], oldest))
        if self._next_start is None:
            self._next_start = float(self._bt[self._start]) + self.options.min_span_s

    @property
    def samples(self) -> int:
        """How many samples the window holds."""
        return self._end - self._start

    @property
    def span(self) -> float:
        """How long a record the window holds [s]."""
        if self.samples < 2:
            return 0.0
        return float(self._bt[self._end - 1] - self._bt[self._start])

    # -- fits ------------------------------------------------------------------
    def poll(self) -> bool:
        """Collect a finished fit and start the next one when it is due; True when a new
        result (or failure) came in. Call it from a timer: it never waits for a fit."""
        new = False
        if self._pending is not None and self._pending.done():
            self._take(self._pending.result())
            self._pending = None
            new = True
        if (
            self._pending is None
            and self._next_start is not None
            and self.samples > 1
            and self._bt[self._end - 1] >= self._next_start
            and self.span >= self.options.min_span_s
        ):
            self._next_start = float(self._bt[self._end - 1]) + self.options.period_s
            a, b = self._start, self._end
            args = (self._bt[a:b].copy(), self._biv[a:b, :2].copy(), self._biv[a:b, 2:].copy())
            self._started = (float(self._bt[a]), float(self._bt[b - 1]))
            if self.executor is None:
                self._take(_fit(*args, self.configured.n_p, self.options.drift))
                new = True
            else:
                self._pending = self.executor.submit(
                    _fit, *args, self.configured.n_p, self.options.drift
                )
        return new

    @property
    def busy(self) -> bool:
        """A fit is running."""
        return self._pending is not None

    def _take(self, out: Identification | str) -> None:
        self.fits += 1
        self.result_window = self._started
        if isinstance(out, str):
            self.failure = out
            self.result = None
        else:
            self.failure = ""
            self.result = out

    # -- what it gives -----------------------------------------------------------
    def determined(self) -> dict[str, float]:
        """The parameters the newest fit determined (the params file's motor keys)."""
        if self.result is None:
            return {}
        section = self.result.motor_section(self.configured.n_p)
        return {k: float(v) for k, v in section.items() if k != "n_p"}

    def model(self) -> MotorParams:
        """The configured motor with the newest fit's parameters in place of its own."""
        d = self.determined()
        m = self.configured
        changes: dict[str, float] = {}
        if "lambda_m" in d:
            changes["lambda_m"] = d["lambda_m"]
        if "R" in d:
            changes["R"] = d["R"]
        if "L_d" in d:
            changes.update(L_d=d["L_d"], L_q=d["L_q"])
        elif "L" in d:
            changes.update(L=d["L"], L_d=0.0, L_q=0.0)
        return replace(m, **changes) if changes else m

    def dead_time_voltage(self) -> float | None:
        """The inverter's dead-time voltage where the newest fit determines it [V]."""
        return None if self.result is None else self.result.dead_time_voltage()

    def summary(self) -> dict[str, float]:
        """The newest fit as numbers: each determined parameter and its standard error
        (``<name>``, ``<name>_std_error``; with drift also ``lambda_m_rate`` [Wb/s] and
        ``R_rate`` [ohm/s]), ``u_dt`` where determined, the fits run."""
        out: dict[str, float] = {"fits": float(self.fits)}
        r = self.result
        if r is None:
            return out
        names = {
            "lambda_m": "lambda_m",
            "R": "R",
            "L_q": "L_q" if r.salient else "L",
            "L_d": "L_d",
            "lambda_m_rate": "lambda_m_rate",
            "R_rate": "R_rate",
        }
        for key, label in names.items():
            if key in r.std_errors:
                out[label] = float(r.values[key])
                out[f"{label}_std_error"] = float(r.std_errors[key])
        u = r.dead_time_voltage()
        if u is not None:
            out["u_dt"] = float(u)
        return out
