"""The estimation session: input, reset policy and statistics around one estimator
(the package docstring says what it counts)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .. import stamps as _stamps
from ..estimators import EstimateBatch, make_estimator
from ..pairing import StampPairer
from ..params import EstimatorParams, MotorParams
from ..stamps import StampGuard
from .diagnostics import Window, diagnose
from .gaps import GapCounter
from .truth import TruthMatcher


class StampEpoch:
    """Integer-nanosecond stamps -> float seconds since the run's epoch.

    Wall-clock stamps (about 1.7e9 s) have only 0.2 us resolution as float
    seconds, which would corrupt dt; seconds since the whole second of the
    first stamp keep full resolution.
    """

    def __init__(self) -> None:
        self.epoch_ns: int | None = None

    def seconds(self, ns: np.ndarray) -> np.ndarray:
        ns = np.asarray(ns, dtype=np.int64)
        if self.epoch_ns is None and ns.shape[0]:
            self.epoch_ns = int(ns[0]) // 1_000_000_000 * 1_000_000_000
        return (ns - (self.epoch_ns or 0)) / 1e9

    def reset(self) -> None:
        self.epoch_ns = None


@dataclass
class Output:
    """What the node publishes after processing a group of samples."""

    stamp_ns: int | None  # newest accepted sample; None when none was accepted
    omega_hat: float
    variance: float
    batch: EstimateBatch
    ns: np.ndarray
    error: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: stamp_ns, omega_hat and variance went to the caller's ``emit`` already
    emitted: bool = False


#: ``emit(stamp_ns, omega_hat, variance)``: the estimate of a group, handed out
#: before the session's statistics are updated (the live node publishes it there)
Emit = Callable[[int, float, float], None]


class EstimationSession:
    """Pairing, reset policy, truth matching and statistics around one estimator.

    Parameters
    ----------
    motor, params
        Estimator configuration (may be replaced at run time, see :meth:`configure`).
    pair_capacity : int
        Bound of the pairing buffer per stream.
    reset_jump_s : float
        Stamps that jump by more than this (either way) are outliers until
        ``stamp_confirm`` consecutive samples confirm the new time base; then
        the estimator resets once. Smaller steps back are rejected as out of
        order.
    stamp_confirm : int
        Consecutive consistent samples that confirm a new time base.
    """

    def __init__(
        self,
        motor: MotorParams,
        params: EstimatorParams,
        pair_capacity: int = 1000,
        reset_jump_s: float = 0.5,
        stamp_confirm: int = 3,
    ):
        self.motor = motor
        self.params = params
        self.estimator = make_estimator(motor, params)
        #: ``sink(t, i_ab, v_ab)``, when set, receives every group's accepted samples
        #: (t in seconds since the session's epoch) after the estimate: an online
        #: identification's window (:class:`sensorless_speed.identify.online.OnlineIdentifier`)
        self.sink: Callable[[np.ndarray, np.ndarray, np.ndarray], None] | None = None
        self.epoch = StampEpoch()
        self.pairer = StampPairer(pair_capacity)
        self.reset_jump_ns = int(reset_jump_s * 1e9)
        self.guard = StampGuard(self.reset_jump_ns, stamp_confirm)
        self.stamps_outlier = 0
        self.samples_nonfinite = 0
        self.stamps_bad = 0
        self.last_ns: int | None = None
        self.pending: list[tuple[int, float, float, float, float]] = []
        self.samples_in = 0
        self.samples_used = 0
        self.samples_rejected = 0
        self.batches_malformed = 0
        self.resets = 0
        #: samples_in at each reset: the sample indices where a new run starts
        self.reset_at: list[int] = []
        self.samples_missing = 0
        self.gaps = GapCounter()
        self.window = Window()
        self.last_event = ""
        self.truth = TruthMatcher()
        self._unpaired_seen = 0
        #: the inputs in use, as the caller knows them: current+voltage or current
        self.inputs = "current+voltage"
        #: what the session waits for, as the caller names it (the node: its topics)
        self.input_hint = "current and voltage samples, or batches"
        #: voltage samples whose current had already been estimated alone (a voltage
        #: publisher discovered after the first currents)
        self.voltage_late = 0
        #: largest |zero sequence| of phase (abc) input since start, per signal
        self.zero: dict[str, float] = {}
        #: samples estimated on the current alone (no voltage on the bus)
        self.current_only = 0
        self.last_psi: float | str = "n/a"
        self.last_phi: float | str = "n/a"

    # -- configuration --------------------------------------------------------
    def configure(self, motor: MotorParams, params: EstimatorParams) -> None:
        """New parameters at run time: a new method restarts from the current estimate."""
        if params.method != self.params.method or motor != self.motor:
            w = self.estimator.omega_hat
            last_t, last_dt = self.estimator.last_t, self.estimator.last_dt
            self.estimator = make_estimator(motor, params)
            self.estimator.reset(omega0=w)
            self.estimator.last_t, self.estimator.last_dt = last_t, last_dt
        else:
            self.estimator.set_params(params)
        self.motor, self.params = motor, params

    # -- input ------------------------------------------------------------------
    def add_half(self, stream: str, ns: int, x: float, y: float) -> bool:
        """One current ("i") or voltage ("v") sample; True when it completed a pair."""
        pair = self.pairer.add("a" if stream == "i" else "b", ns, (x, y))
        if pair is None:
            return False
        stamp, (i1, i2), (v1, v2) = pair
        self.pending.append((stamp, i1, i2, v1, v2))
        return True

    def add_current_only(self, ns: int, x: float, y: float) -> None:
        """A current sample of a drive that publishes no voltage (processed with v = 0)."""
        self.pending.append((ns, x, y, 0.0, 0.0))
        self.current_only += 1

    def release_currents(self) -> int:
        """Estimate the currents waiting for a voltage on the current alone; returns how many.

        For a voltage that fell silent: what waited for it is not dropped.
        """
        waiting = self.pairer.take("a")
        for ns, (x, y) in waiting:
            self.add_current_only(ns, x, y)
        return len(waiting)

    def note_zero_sequence(self, stream: str, zero: float) -> None:
        """The zero sequence of a phase (abc) sample: reported (largest since start), not used."""
        key = "zero_sequence_current" if stream == "i" else "zero_sequence_voltage"
        if math.isfinite(zero):
            self.zero[key] = max(self.zero.get(key, 0.0), abs(zero))

    def flush(self, now_ns: int | None = None, emit: Emit | None = None) -> Output | None:
        """Process the completed pairs waiting in :attr:`pending` (``emit``: :meth:`process`)."""
        if not self.pending:
            return None
        rows = np.array(self.pending, dtype=np.float64)
        ns = np.array([p[0] for p in self.pending], dtype=np.int64)
        self.pending.clear()
        return self.process(ns, rows[:, 1:3], rows[:, 3:5], now_ns, emit=emit)

    def add_truth(self, ns: int, omega: float) -> None:
        """A true speed sample (encoder or simulator) at stamp ns."""
        self.truth.add_truth(ns, omega, self.window)

    def note_malformed(self) -> None:
        self.batches_malformed += 1
        self.window.malformed += 1

    # -- processing ---------------------------------------------------------------
    def process(
        self,
        ns: np.ndarray,
        i_ab: np.ndarray,
        v_ab: np.ndarray,
        now_ns: int | None = None,
        bad: np.ndarray | None = None,
        emit: Emit | None = None,
    ) -> Output | None:
        """Run samples (stamps ns) through the estimator, resetting on a jump back.

        ``bad`` marks rows whose stamp could not be read; they count as non-finite.
        ``emit``, when given, receives the group's estimate (the returned
        Output's stamp_ns, omega_hat and variance) as soon as the estimator has
        run, before truth matching and statistics, and the Output says
        ``emitted``; a group split by a reset emits nothing (the caller uses the
        Output).
        """
        ns = np.asarray(ns, dtype=np.int64)
        if ns.shape[0] == 0:
            return None
        i_ab = np.asarray(i_ab, dtype=np.float64).reshape(-1, 2)
        v_ab = np.asarray(v_ab, dtype=np.float64).reshape(-1, 2)
        ok = None if bad is None or not bad.any() else ~bad
        outlier, events = self.guard.classify(ns, ok, self.gaps.dt_nominal)
        if ok is not None or outlier.any():
            i_ab = i_ab.copy()
            if ok is not None:
                i_ab[~ok] = np.nan
            i_ab[outlier] = np.nan
        out: Output | None = None
        start = 0
        gap_credit = 0
        for ev in events:
            if not ev.reset:
                self.last_event = f"stamps jumped forward by {ev.jump_s:.3f} s: a gap, no reset"
                # the confirming samples arrived: the gap counter must not count them
                gap_credit += self.guard.confirm - 1
                continue
            sl = slice(start, ev.index)
            part = self._process(ns[sl], i_ab[sl], v_ab[sl], now_ns, outlier[sl])
            out = _join(out, part)
            way = "back" if ev.jump_s < 0 else "forward"
            nom = self.gaps.dt_nominal
            if ev.jump_s > 0 and nom:
                # a forward jump may be a long dropout: count what it skipped
                skipped = max(int(round(ev.jump_s * 1e9 / nom)) - 1, 0)
                self.samples_missing += skipped
                self.window.missing += skipped
            self.reset(
                f"stamps jumped {way} by {abs(ev.jump_s):.3f} s (confirmed by "
                f"{self.guard.confirm} samples): estimator reset"
            )
            self.reset_at.append(self.samples_in)
            start = ev.index
        part = self._process(
            ns[start:],
            i_ab[start:],
            v_ab[start:],
            now_ns,
            outlier[start:],
            emit if start == 0 else None,
        )
        if gap_credit:
            credit = min(gap_credit, self.samples_missing)
            self.samples_missing -= credit
            self.window.missing -= min(credit, self.window.missing)
        return _join(out, part)

    def _process(self, ns, i_ab, v_ab, now_ns, outlier, emit=None) -> Output | None:
        if ns.shape[0] == 0:
            return None
        t = self.epoch.seconds(ns)
        r = self.estimator.update(t, i_ab, v_ab)
        acc_ns = ns[r.accepted]
        w_acc = r.omega_hat[r.accepted]
        emitted = emit is not None and acc_ns.shape[0] > 0
        if emitted:
            # the estimate first: a subscriber need not wait for the bookkeeping
            emit(int(acc_ns[-1]), float(w_acc[-1]), self.estimator.variance)
        if self.sink is not None and acc_ns.shape[0]:
            acc = r.accepted
            self.sink(t[acc], i_ab[acc], v_ab[acc])
        # the estimator sees outliers as non-finite samples (their current is NaN)
        if is_small_group(outlier):
            n_out = outlier.tolist().count(True)
        else:
            n_out = int(np.count_nonzero(outlier))
        self.stamps_outlier += n_out
        self.samples_nonfinite += r.n_nonfinite - n_out
        self.stamps_bad += r.n_bad_stamp
        if acc_ns.shape[0]:
            missing = self.gaps.count(acc_ns, self.last_ns)
            self.samples_missing += missing
            self.window.missing += missing
            self.last_ns = (
                int(acc_ns[-1]) if self.last_ns is None else max(self.last_ns, int(acc_ns[-1]))
            )
        n = r.n_in
        self.samples_in += n
        self.samples_used += r.n_accepted
        self.samples_rejected += r.n_rejected
        w = self.window
        w.samples += n
        w.used += r.n_accepted
        w.rejected += r.n_rejected
        w.nonfinite += r.n_nonfinite - n_out
        w.bad_stamp += r.n_bad_stamp
        w.outlier += n_out
        w.excited += r.n_excited
        if r.n_excited:
            w.phi2_sum += float(np.dot(r.phi[r.excited], r.phi[r.excited]))
            res = r.residual[r.excited]
            w.res2_sum += float(np.dot(res, res))
        if now_ns is not None and acc_ns.shape[0]:
            lat = (now_ns - int(acc_ns[-1])) / 1e6
            if 0 <= lat < 60_000:
                w.latency_sum += lat
                w.latency_n += 1
                w.latency_max = max(w.latency_max, lat)
        if acc_ns.shape[0]:
            last = int(np.flatnonzero(r.accepted)[-1])
            self.last_psi, self.last_phi = float(r.psi[last]), float(r.phi[last])
        error = self.truth.match(acc_ns, w_acc, self.window)
        return Output(
            stamp_ns=int(acc_ns[-1]) if acc_ns.shape[0] else None,
            omega_hat=float(w_acc[-1]) if acc_ns.shape[0] else self.estimator.omega_hat,
            variance=self.estimator.variance,
            batch=r,
            ns=ns,
            error=error,
            emitted=emitted,
        )

    def reset(self, why: str) -> None:
        """Forget the estimate and the timeline (after a confirmed jump of the stamps)."""
        self.estimator.reset()
        self.epoch.reset()
        self.last_ns = None
        self.gaps.reset()
        self.truth.reset()
        self.resets += 1
        self.window.resets += 1
        self.last_event = why

    # -- diagnostics ------------------------------------------------------------
    def snapshot(
        self,
        period_s: float,
        since_input_s: float | None,
        stale_timeout_s: float = 2.0,
        residual_warn: float = 0.05,
        excitation_warn: float = 0.5,
    ) -> tuple[int, str, dict]:
        """(level, message, key values) for the last window; starts a new window
        (:func:`.diagnostics.diagnose`)."""
        w = self.window
        self.window = Window()
        unpaired = self.pairer.dropped - self._unpaired_seen
        self._unpaired_seen = self.pairer.dropped
        w.unpaired = unpaired
        return diagnose(
            self,
            w,
            unpaired,
            period_s,
            since_input_s,
            stale_timeout_s,
            residual_warn,
            excitation_warn,
        )


def is_small_group(x: np.ndarray) -> bool:
    """A few samples: Python lists beat numpy's per-call cost."""
    return x.shape[0] <= _stamps.SMALL_GROUP


def _join(a: Output | None, b: Output | None) -> Output | None:
    """One output for two consecutive groups of samples (split at a reset)."""
    if a is None or b is None:
        return a or b
    ba, bb = a.batch, b.batch
    cat = np.concatenate
    batch = EstimateBatch(
        t=cat((ba.t, bb.t)),
        omega_hat=cat((ba.omega_hat, bb.omega_hat)),
        psi=cat((ba.psi, bb.psi)),
        phi=cat((ba.phi, bb.phi)),
        residual=cat((ba.residual, bb.residual)),
        variance=bb.variance,
        accepted=cat((ba.accepted, bb.accepted)),
        excited=cat((ba.excited, bb.excited)),
        n_nonfinite=ba.n_nonfinite + bb.n_nonfinite,
        n_bad_stamp=ba.n_bad_stamp + bb.n_bad_stamp,
        n_excited=ba.n_excited + bb.n_excited,
        variance_series=(
            None
            if ba.variance_series is None or bb.variance_series is None
            else cat((ba.variance_series, bb.variance_series))
        ),
        angle=None if ba.angle is None or bb.angle is None else cat((ba.angle, bb.angle)),
    )
    return Output(
        stamp_ns=b.stamp_ns if b.stamp_ns is not None else a.stamp_ns,
        omega_hat=b.omega_hat,
        variance=b.variance,
        batch=batch,
        ns=cat((a.ns, b.ns)),
        error=cat((a.error, b.error)),
    )
