"""The fit: steady windows first, then the transients with their speed, jackknife standard
errors, the refusals; :func:`identify` on arrays and :func:`identify_recording` on a
recording.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares

from .options import N_PAR, PARAMETERS, IdentificationError, IdentifyOptions
from .report import Identification, _points, _reason
from .residuals import _geometry, _model, _residuals
from .speed_model import (
    _start,
    departures,
    speed_basis,
    steady_samples,
    with_speed_basis,
)
from .windows import _Windows, make_windows


def _fit(
    win: _Windows,
    start: np.ndarray,
    free: np.ndarray,
    salient: bool,
    max_nfev: int = 100,
) -> tuple[np.ndarray, np.ndarray]:
    # (Levenberg-Marquardt converges in tens of steps here; beyond 100 it crawls
    # along a direction the record does not determine, which the refusals catch.)
    """Least squares over the free parameters and the speed corrections (analytic Jacobian).

    ``start`` holds the 5 parameters (and, optionally, the corrections);
    returns (parameters and corrections, Jacobian of the free parameters).
    """
    n_corr = win.G.shape[1]
    p = np.zeros(N_PAR + n_corr)
    p[: min(len(start), len(p))] = start[: len(p)]
    mask = np.r_[free, np.ones(n_corr, bool)]
    if not mask.any():
        return p, np.zeros((len(win.a), 0))

    def full(x: np.ndarray) -> np.ndarray:
        q = p.copy()
        q[mask] = x
        return q

    def fun(x: np.ndarray) -> np.ndarray:
        return _model(full(x), win, salient, jacobian=False)[0]

    cols = np.flatnonzero(mask)

    def jac(x: np.ndarray):
        return _model(full(x), win, salient)[1][:, cols]

    typical = np.array(
        [max(abs(p[0]), 1e-6), 1.0, 1e-3, 1e-3, 1.0, 0.1, 0.1, 1e-3 * abs(p[0]) + 1e-9, 0.01]
    )
    scale = np.r_[typical[free], np.ones(n_corr)]
    res = least_squares(fun, p[mask], jac=jac, x_scale=scale, method="lm", max_nfev=max_nfev)
    p[mask] = res.x
    return p, res.jac[:, : int(free.sum())]


def identify(
    t: np.ndarray,
    i_ab: np.ndarray,
    v_ab: np.ndarray,
    omega_e: np.ndarray,
    hold: dict[str, float] | None = None,
    options: IdentifyOptions = IdentifyOptions(),
    trusted: np.ndarray | None = None,
    delay: int | None = None,
    lead_s: float = 0.0,
    onsets: np.ndarray | None = None,
) -> Identification:
    """Identify lambda_m, R, L_q, L_d (and the dead-time voltage) from a record, given a speed.

    Parameters
    ----------
    t : ndarray (n,)
        Sample times [s], increasing.
    i_ab, v_ab : ndarray (n, 2)
        Stator current [A] and voltage [V] (alpha, beta); v_ab[k] is the
        voltage over the period from t_k, or from t_k+1 (``delay`` = 1; None
        takes ``options.delay``).
    omega_e : ndarray (n,)
        Electrical speed [rad/s] (n_p times the mechanical estimate or truth).
    hold : dict
        Parameters held at a known value (``lambda_m``, ``R``, ``L_q``,
        ``L_d``; ``L`` holds both inductances).
    trusted : ndarray (n,) of bool
        Samples where the speed is trusted; a window is used when its first
        and last sample are. None trusts every sample. Elsewhere the speed
        follows the rotor's mechanics, fitted (:func:`speed_basis`).
    lead_s : float
        How long a run of untrusted samples starts before its transient [s]
        (where a load step would be; :func:`speed_basis`).
    onsets : ndarray
        Times [s] at which the estimate starts to lag anew (:func:`departures`):
        a further load step each, inside a run (:func:`speed_basis`).

    Raises
    ------
    IdentificationError
        When the record identifies nothing (no rotation, no usable samples).
    """
    # a window of a degenerate span (no current, one sample, a chord of zero length)
    # makes 0/0 in its terms: the fit judges every value's finiteness itself and says
    # what it could not determine, so numpy's warnings are no message for the user
    with np.errstate(divide="ignore", invalid="ignore"):
        return _identify(t, i_ab, v_ab, omega_e, hold, options, trusted, delay, lead_s, onsets)


def _identify(
    t, i_ab, v_ab, omega_e, hold, options, trusted, delay, lead_s, onsets
) -> Identification:
    hold = _holdings(hold)
    t, i_ab, v_ab, omega_e, trusted = _usable(t, i_ab, v_ab, omega_e, trusted)
    if delay is None:
        delay = options.delay
    base, basis = speed_basis(t, i_ab, v_ab, omega_e, trusted, lead_s, onsets=onsets)

    def place(speed: np.ndarray, columns: np.ndarray) -> list[_Windows]:
        return [
            _trusted_windows(t, i_ab, v_ab, speed, columns, options, delay, f) for f in PLACEMENTS
        ]

    def reposition(win: _Windows, c: np.ndarray | None, p: np.ndarray) -> list[_Windows]:
        # the torque from the motor's current (the measured one less the fitted
        # offsets) and the air gap's power (the fitted losses out); the
        # columns matched to the speed ``win`` fitted (c None: to the estimate)
        speed, columns = win.placement
        fitted = omega_e if c is None else speed + columns @ c
        shift = np.array([p[5], p[6]])
        columns = speed_basis(t, i_ab - shift, v_ab, omega_e, trusted, lead_s, p[1], p[4], onsets)[
            1
        ]
        runs = ~trusted
        c = np.linalg.lstsq(columns[runs], (fitted - base)[runs], rcond=None)[0]
        return place(base + columns @ c, columns)

    win, *others = place(base, basis)
    try:
        result = _identify_windows(win, hold, options, others, reposition=reposition)
    except IdentificationError:
        # the speed corrections may take what the steady windows alone determine
        if not win.G.shape[1]:
            raise
        plain = _steady_part(win)
        if len(plain.a) < MIN_WINDOWS:
            raise
        others = [_steady_part(w) for w in others]
        result = _identify_windows(plain, hold, options, others, steady_only=True)
        result.notes.append(
            "transients: left out (with the speed fitted there, lambda_m was not determined)"
        )
    if not trusted.any():
        # no trusted end to hold a transient to: the speed was taken as it is
        result.notes.append(
            "speed: never steady in this recording; taken as it is (a lagging estimate "
            "biases lambda_m: record a steady part, or use --use-truth)"
        )
    result.delay = delay
    return result


def _holdings(hold: dict[str, float] | None) -> dict[str, float]:
    """Held values with ``L`` spelled out as L_d = L_q = L."""
    hold = {k: float(v) for k, v in (hold or {}).items()}
    if "L" in hold:
        L = hold.pop("L")
        hold.setdefault("L_q", L)
        hold.setdefault("L_d", L)
    unknown = set(hold) - set(PARAMETERS)
    if unknown:
        raise ValueError(f"cannot hold {sorted(unknown)}: known are {', '.join(PARAMETERS)}, L")
    return hold


def _usable(t, i_ab, v_ab, omega_e, trusted):
    """The finite samples (as arrays), the others dropped."""
    t = np.asarray(t, dtype=float)
    i_ab = np.asarray(i_ab, dtype=float)
    v_ab = np.asarray(v_ab, dtype=float)
    omega_e = np.asarray(omega_e, dtype=float)
    trusted = np.ones(len(t), bool) if trusted is None else np.asarray(trusted, bool)
    good = np.isfinite(t) & np.isfinite(i_ab).all(axis=1) & np.isfinite(v_ab).all(axis=1)
    good &= np.isfinite(omega_e)
    if good.sum() < 3:
        raise IdentificationError("nothing to identify: fewer than 3 finite samples")
    return t[good], i_ab[good], v_ab[good], omega_e[good], trusted[good]


def _trusted_windows(t, i_ab, v_ab, omega_e, basis, options, delay, phase) -> _Windows:
    """The windows over the speed ``omega_e``, with the speed corrections of ``basis``."""
    win = make_windows(t, i_ab, v_ab, omega_e, options, delay, phase)
    if len(win.a) < MIN_WINDOWS:
        top = float(np.max(np.abs(omega_e))) if len(omega_e) else 0.0
        raise IdentificationError(
            f"nothing to identify: {len(win.a)} windows with rotation (electrical speed at "
            f"most {top:.3g} rad/s; a window of at most {options.max_window_s * 1e3:g} ms "
            f"needs {options.min_rotation:g} rad): record the motor running"
        )
    return replace(with_speed_basis(win, t, basis), placement=(omega_e, basis))


def _rms(p: np.ndarray, win: _Windows, salient: bool) -> float:
    return float(np.sqrt(np.mean(_residuals(p, win, salient) ** 2)))


#: A current that never exceeds this [A] (nor 10 noise deviations) carries no parameter.
NO_CURRENT_A = 1e-6
#: Fewest windows a fit takes: twice the seven parameters of a motor that does not drift.
MIN_WINDOWS = 14


#: Function evaluations of a jackknife refit (it starts at the whole record's solution).
JACKKNIFE_STEPS = 20


#: Placements of the window chain (fractions of a half window): the first is the
#: fit, the others are refitted to measure how much the result depends on where
#: the windows fall (:func:`_identify_windows`).
PLACEMENTS = (0.0, 0.25, 0.5, 0.75)


#: How closely the transients (their speed fitted) must agree with the steady windows on lambda_m.
LAMBDA_AGREEMENT = 0.005


#: Spread of i_d (1..99 %) against the largest current below which L_d is not
#: identified. Measured (seed 0): the non-salient robot motor under i_d = 0 spreads
#: 1.2-1.4 % (fitted as salient it would report L_d 27 % off with se 11 %); the
#: IPM's ramps under a constant load 4.4 % (L_d then within 2 %; non-salient, its
#: L_q was 7 % and R 5 % off with the true speed).
D_CURRENT_SPREAD = 0.03


def _d_spread(p: np.ndarray, win: _Windows) -> float:
    """How far i_d (at the fitted rotor angle) spreads over the windows, 1 to 99 % [A]."""
    lo, hi = np.percentile(_geometry(p, win).proj, [1, 99])
    return float(hi - lo)


def _d_current_moves(p: np.ndarray, win: _Windows) -> bool:
    """Whether i_d spreads enough to tell L_d from L_q (3 % of the largest current)."""
    return _d_spread(p, win) > D_CURRENT_SPREAD * float(np.percentile(np.abs(win.Q), 99))


def _significant_offsets(
    win: _Windows, hold: dict[str, float], options: IdentifyOptions
) -> tuple[float, float] | None:
    """The current sensors' offsets when the record shows them, else None (held at 0).

    Fitted on the windows whose speed is trusted; shown means beyond 3 jackknife
    standard errors and beyond the current's noise in alpha or beta (free offsets
    on a clean record only add freedom that the dead-time and resistance terms
    then share).
    """
    plain = _steady_part(win)
    if len(plain.a) < MIN_WINDOWS:
        return None
    p = _raw_fit(plain, hold, options, _start(plain, hold))
    free = np.array([n not in hold for n in PARAMETERS])
    free[3] &= bool(p[3] != p[2])
    free[4] &= options.dead_time
    if not (free[5] and free[6]):
        return None
    se = np.full(N_PAR, np.inf)
    se[free] = _jackknife(plain, p, free, bool(free[3]), options.blocks)
    # shown: beyond 3 standard errors, and above the current's noise (a smaller
    # offset moves no zero crossing that the noise does not move already)
    noise = plain.periods.sigma
    if any(abs(p[k]) > max(3.0 * se[k], noise) for k in (5, 6)):
        return float(p[5]), float(p[6])
    return None


def _steady_part(win: _Windows) -> _Windows:
    """The windows that no speed correction moves (their speed trusted), without the corrections."""
    if not win.G.shape[1]:
        return win
    return _plain(win.take(np.asarray(abs(win.G).sum(axis=1)).ravel() == 0))


def _same(win: _Windows) -> _Windows:
    return win


def _plain(win: _Windows) -> _Windows:
    """The windows without speed corrections (their speed taken as it is)."""
    empty = np.zeros((len(win.a), 0))
    return replace(win, G=empty, H=empty)


def _raw_fit(
    win: _Windows, hold: dict[str, float], options: IdentifyOptions, start: np.ndarray
) -> np.ndarray:
    """Every parameter fitted (none judged): salient, or with L_d = L_q when that fits as well.

    The best of three inductance guesses; a salient fit whose L_d is
    implausible (outside 0.2..5 L_q) is replaced by the non-salient one.
    """
    free = np.array([n not in hold for n in PARAMETERS])
    free[4] &= options.dead_time
    best = None
    for scale in (0.3, 1.0, 3.0) if free[2] else (1.0,):
        guess = start.copy()
        guess[2] *= scale
        if free[3]:
            guess[3] = guess[2]
        if free[4]:
            # the offsets first with no dead-time term (then they enter only as R times
            # themselves, a smooth problem), so that the sign integrals start near them
            first = free.copy()
            first[4] = False
            guess, _ = _fit(win, guess, first, True)
        p, _ = _fit(win, guess, free, True)
        rms = _rms(p, win, True)
        if best is None or rms < best[0]:
            best = (rms, p)
    p = best[1]
    if not (0.2 * p[2] < p[3] < 5.0 * p[2]) and "L_d" not in hold:
        q = start.copy()
        free[3] = False
        p, _ = _fit(win, q, free, False)
        p[3] = p[2]
    return p


def _jackknife(
    win: _Windows, p: np.ndarray, free: np.ndarray, salient: bool, blocks: int
) -> np.ndarray:
    """Delete-one-block jackknife standard errors of the free parameters."""
    edges = np.linspace(win.t_mid[0], win.t_mid[-1], blocks + 1)
    part = np.clip(np.searchsorted(edges, win.t_mid, side="right") - 1, 0, blocks - 1)
    est = []
    for g in range(blocks):
        keep = part != g
        if keep.sum() < free.sum() + 2:
            continue
        # warm-started from the whole fit: a few steps suffice
        q, _ = _fit(win.take(keep), p, free, salient, max_nfev=JACKKNIFE_STEPS)
        est.append(q[:N_PAR][free])
    est = np.array(est)
    g = len(est)
    if g < 2:
        return np.full(int(free.sum()), np.inf)
    return np.sqrt((g - 1) / g * ((est - est.mean(axis=0)) ** 2).sum(axis=0))


def _identify_windows(
    win: _Windows,
    hold: dict[str, float],
    options: IdentifyOptions,
    others: list[_Windows] | None = None,
    steady_only: bool = False,
    reposition: Callable[..., list[_Windows]] | None = None,
) -> Identification:
    """Fit every parameter not held, then judge each by its standard error.

    A parameter that is not identified stays in the fit (a nuisance, so that
    it biases nothing else) but is refused: not reported, not written.
    ``others`` are the same record's windows at other placements: the fit
    is repeated on each (same model, same windows kept), and the spread of
    those fits adds to the jackknife's variance. A parameter that the record
    determines does not move with the windows' placement; one that only
    the model's small errors determine (an inductance from steady states
    alone, where it is a second-order term) moves, while the jackknife,
    which keeps the placement, can report it to a few percent.

    With only steady windows (``steady_only``, or the transients left out)
    the inductances are refused: in a steady state L_q i_q is in quadrature
    with the flux and changes its magnitude only to second order, while
    L_d i_d (MTPA) changes it to first order, so that a non-salient fit's
    L is L_d, consistently over blocks and placements (seen: the IPM's L
    40 % low with a standard error of 5 %). The transients' current steps,
    fitted with their speed, show L_q to first order.

    ``reposition(win, c, p)`` places the windows anew (all placements) by the
    speed that ``win``'s corrections ``c`` give, the torque taken from the current
    less the fitted sensor offsets (IPM with offsets, seed 0: L_q -6.3 ->
    -3.7 %). A window spans a fixed rotation of
    the speed it is placed by: placed by the base (a line across each
    transient, tens of rad/s off) the transients' windows span other
    rotations than the fit then finds, and their chords are fitted worse
    (IPM, seed 0: rms residual 30 % higher, L_q -7.5 % and L_d +23 %,
    against -2.4 % and -1.9 % placed by the fitted speed). So once the
    transients are accepted, the windows are placed by the fitted speed and
    fitted again (a second round moves L_q by 0.01 %).

    Before that the transients' fit is started a second time, at the estimate
    with the torque from the air gap's power (``reposition(win, None, p1)``), and
    the lower residual is kept: from the line, windows that span other
    rotations than the rotor's held the fit of the IPM's ramp record in a
    wrong minimum at two of five seeds (R -10.7 ohm, lambda_m 1.3 % off, the
    transients then left out); near zero speed the losses outweigh the
    mechanical power, so the terminals' power gives the torque's sign wrong
    there (the fitted speed 3 rad/s rms off through the reversal, 0.06 with
    the losses out).
    """
    reduce = _same
    names = list(PARAMETERS)
    notes = []
    user_hold = dict(hold)
    hold = dict(hold)
    if not options.drift:
        hold.setdefault("lambda_m_rate", 0.0)
        hold.setdefault("R_rate", 0.0)
    no_current: dict[str, str] = {}
    i_max = float(np.max(win.current))
    if i_max <= max(10.0 * win.periods.sigma, NO_CURRENT_A):
        # nothing to see R, L or the inverter's errors through: only lambda_m
        line = (
            f"not identified: the current stayed at the noise level (at most {i_max:.2g} A); "
            "a recording under load identifies it"
        )
        for name in ("R", "L_q", "L_d"):
            if name not in hold:
                no_current[name] = f"{'L' if name == 'L_q' else name}: {line}"
        hold.update(
            {n: hold.get(n, 0.0) for n in ("R", "L_q", "L_d")},
            u_dt=0.0,
            offset_alpha=0.0,
            offset_beta=0.0,
        )
    offsets = _significant_offsets(win, hold, options) if not no_current else None
    if offsets is None:
        hold.update(offset_alpha=0.0, offset_beta=0.0)
    else:
        notes.append(
            f"current sensor offsets fitted: {offsets[0]:+.3g} A (alpha), {offsets[1]:+.3g} A "
            "(beta)"
        )
    start = _start(win, hold)
    if win.G.shape[1]:
        # first the windows whose speed is trusted; then all, with the speed
        # corrections, unless that contradicts them (lambda_m beyond 3 of
        # their standard errors: the transients' speed was not found)
        plain = _steady_part(win)
        if len(plain.a) >= MIN_WINDOWS:
            p1 = _raw_fit(plain, hold, options, start)
            p = _raw_fit(win, hold, options, p1[:N_PAR])
            if reposition is not None:
                # a second start: the speed at the estimate, the torque with the
                # steady windows' losses and offsets; the better fit goes on
                win_e, *others_e = reposition(win, None, p1[:N_PAR])
                p_e = _raw_fit(win_e, hold, options, p1[:N_PAR])
                if _rms(p_e, win_e, True) < _rms(p, win, True):
                    win, others, p = win_e, others_e, p_e
            free1 = np.array([n not in hold for n in names])
            free1[3] &= bool(p1[3] != p1[2])
            free1[4] &= options.dead_time
            se1 = _jackknife(plain, p1, free1, bool(free1[3]), options.blocks)
            if free1[0] and abs(p[0] - p1[0]) > max(3.0 * se1[0], LAMBDA_AGREEMENT * p1[0]):
                notes.append(
                    f"transients: left out (with the speed fitted there, lambda_m moves "
                    f"{abs(p[0] / p1[0] - 1) * 100:.2g} % from the steady windows' value)"
                )
                win, reduce, steady_only = plain, _steady_part, True
            elif reposition is not None:
                win, *others = reposition(win, p[N_PAR:], p[:N_PAR])
                p = p[:N_PAR]
        else:
            win, reduce = _plain(win), _plain
            notes.append("transients: left out (too few steady windows to anchor them)")
    p = _raw_fit(win, hold, options, start if not win.G.shape[1] else p)
    salient = bool(p[3] != p[2]) or ("L_d" in hold and hold["L_d"] != hold.get("L_q"))
    if salient and "L_d" not in hold and not _d_current_moves(p, win):
        salient = False
        free_ns = np.array([n not in hold for n in names])
        free_ns[3] = False
        free_ns[4] &= options.dead_time
        p, _ = _fit(win, p, free_ns, False)
    while True:
        free = np.array([n not in hold for n in names])
        free[3] &= salient
        free[4] &= options.dead_time
        p, jac = _fit(win, p, free, salient)
        se = np.full(len(names), np.nan)
        se[free] = _jackknife(win, p, free, salient, options.blocks)
        if others:
            moved = [p[:N_PAR][free]]
            for other in others:
                other = reduce(other)
                if len(other.a) > free.sum() + 2:
                    moved.append(
                        _fit(other, p, free, salient, max_nfev=JACKKNIFE_STEPS)[0][:N_PAR][free]
                    )
            if len(moved) > 1:
                se[free] = np.hypot(se[free], np.std(moved, axis=0, ddof=1))
        refused: dict[str, str] = {}
        for k in np.flatnonzero(free[:4]):  # u_dt and the offsets are nuisances, never judged
            if not (p[k] > 0 and se[k] < options.max_relative_error * p[k]):
                refused[names[k]] = _reason(names[k], p[k], se[k], _d_spread(p, win))
        # a record that determines neither inductance does not tell a salient motor
        # either: its i_d spread is then the fitted angle's error, not the motor's
        if not (salient and free[2] and free[3] and "L_q" in refused and "L_d" in refused):
            break
        salient = False
        p[3] = p[2]
    refused.update(_carried_by_r(win, p, se, free, salient, refused, options))
    if not salient and "L_d" not in hold:
        refused["L_d"] = _reason("L_d", spread=_d_spread(p, win))
    if steady_only:
        for name in ("L_q", "L_d"):
            if name not in hold:
                refused[name] = _reason(name, steady=True)
    refused.update(no_current)
    if "lambda_m" in refused:
        raise IdentificationError("nothing to identify: " + refused["lambda_m"].split(": ", 1)[-1])
    if not salient:
        p[3] = p[2]
    values = dict(zip(names, (float(x) for x in p)))
    std, points = {}, {}
    for col, k in enumerate(np.flatnonzero(free)):
        if names[k] not in refused:
            std[names[k]] = float(se[k])
            points[names[k]] = _points(win, jac[:, col])
    return Identification(
        values=values,
        std_errors=std,
        held={n: float(user_hold[n]) for n in names[:4] if n in user_hold},
        refused=refused,
        points=points,
        windows=len(win.a),
        delay=0,
        rms_residual=_rms(p, win, salient),
        salient=salient,
        notes=notes,
    )


def _carried_by_r(win, p, se, free, salient, refused, options) -> dict[str, str]:
    """The parameters that only an undetermined R determines, each with its line (``se``:
    the fit's standard errors).

    A refused R stays in the fit as a nuisance, free to take whatever value fits; where
    the record cannot tell it (one operating point: its drop R i and the inverter's
    u_dt s(i) lie along the current, and with MTPA's i_d so does part of the flux), the
    parameters confounded with it go where it goes, and it can go below zero (the IPM
    at one steady speed and load: R -31 ohm, lambda_m 51 % high with a standard error of
    0.9 %). A negative R is no resistance: the fit is repeated with R held at 0, the
    nearest that is one, and a parameter that moves by more than three of its standard
    errors is refused with it (that error would not be its uncertainty)."""
    names = list(PARAMETERS)
    k = names.index("R")
    if "R" not in refused or not free[k] or not p[k] < 0.0:
        return {}
    q = np.array(p, dtype=float)
    q[k] = 0.0
    fixed = free.copy()
    fixed[k] = False
    at_zero = _fit(win, q, fixed, salient)[0]
    out = {}
    for j in np.flatnonzero(free[:4]):
        name = names[j]
        if j == k or name in refused:
            continue
        moved = abs(at_zero[j] - p[j])
        if not moved <= 3.0 * se[j]:
            shown = "L" if name == "L_q" and not salient else name
            out[name] = (
                f"{shown}: not determined: the fit found it with R at {p[k]:.3g} ohm, and it "
                f"moves by {100 * moved / abs(p[j]):.2g} % with R at 0; the record does not "
                "tell R from the inverter's voltage and the flux (one operating point): a "
                "load or speed change under load separates them"
            )
    return out


def identify_recording(
    t: np.ndarray,
    i_ab: np.ndarray,
    v_ab: np.ndarray,
    n_p: int,
    omega_truth: np.ndarray | None = None,
    hold: dict[str, float] | None = None,
    options: IdentifyOptions = IdentifyOptions(),
) -> Identification:
    """Identify a motor from a recording: the speed from the truth, or estimated with n_p only.

    With ``omega_truth`` (mechanical [rad/s], at the samples) the speed is
    taken as it is. Without, it is the parameter-free ``frequency`` estimate
    where that is steady (:func:`steady_samples`), and in the transients,
    where the estimate lags, the rotor's mechanics are fitted with the
    parameters (:func:`speed_basis`).
    """
    from ..estimators import FrequencyEstimator
    from ..params import EstimatorParams, MotorParams

    if omega_truth is not None:
        result = identify(t, i_ab, v_ab, n_p * np.asarray(omega_truth), hold, options)
        result.notes.append("speed: the recording's truth")
        return result
    t = np.asarray(t, float)
    est = FrequencyEstimator(MotorParams(n_p=n_p), EstimatorParams(method="frequency"))
    batch = est.update(t, np.asarray(i_ab, float), np.asarray(v_ab, float))
    steady = steady_samples(t, batch.psi, batch.omega_hat, est.bandwidth)
    lead_s = 1.0 / est.bandwidth
    onsets = departures(t, batch.psi, batch.omega_hat, est.bandwidth)
    result = identify(
        t,
        i_ab,
        v_ab,
        n_p * batch.omega_hat,
        hold,
        options,
        trusted=steady,
        lead_s=lead_s,
        onsets=onsets,
    )
    result.notes.append(
        f"speed: parameter-free estimate (frequency), steady on {100 * steady.mean():.0f} % "
        "of the samples; in the transients the rotor's mechanics (torque from the current, "
        f"a load step at each of {len(onsets)} departures) fitted with the parameters"
    )
    return result
