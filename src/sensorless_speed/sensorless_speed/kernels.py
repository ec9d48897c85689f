"""Compiled per-sample kernels of the estimators (numba), equal to the float path.

Every method's per-sample step (:meth:`SpeedEstimator._update_small`: input
checks, stamp order, regression, noise floors, gradient or RLS law, running
variance) compiled by numba into one loop over the samples. The loop is the
same arithmetic in the same order as the plain-float path, so the kernel
equals it to rounding (tested to 1e-12, bad input included); both equal the
numpy array path, which stays the reference and the fallback. The frequency
methods have no second copy here: the loop calls the steps of
:mod:`sensorless_speed.tracking`, compiled in that module, which the float
path runs as they are.

The estimator's state goes in and out as one float64 vector (:data:`STATE`
slots, filled by each class's ``_pack``/``_unpack``); parameters as another
(:data:`PARAM` slots). ``None`` states (no sample yet) are NaN or a flag 0.

Compilation is cached on disk (``cache=True``) and done by :func:`warm_up`,
which the live node calls at start-up, before it subscribes: no first-sample
JIT delay. ``SENSORLESS_KERNEL=numpy`` (environment) or
``SpeedEstimator.kernel = False`` turns the kernel off; without numba it is off.
"""

from __future__ import annotations

import importlib.util
import math
import os
import types

import numpy as np

from . import tracking
from .methods import METHODS
from .tracking import FX_THETA, FX_X_HAVE, MAX_SPEED, MO_HAVE, MO_THETA
from .tracking import angle_lead as _angle_lead
from .tracking import flux_pll_step as _flux_pll
from .tracking import frequency_step as _frequency
from .tracking import hybrid_step as _hybrid
from .tracking import noise_step as _noise

#: The kernel's state vector (float64), declared once: (block, length) in order; the
#: blocks' offsets below are read off it. Each estimator's ``_pack``/``_unpack`` fills
#: the blocks its method uses.
STATE_LAYOUT = (
    ("omega", 1),  # omega_hat [rad/s]
    ("var", 1),  # the running variance
    ("last_t", 1),  # the newest accepted stamp [s] (NaN: none yet)
    ("last_dt", 1),  # the step before it [s] (0: none yet)
    ("noise_a", tracking.NOISE),  # the paper methods' noise floors of i and v
    ("noise_b", tracking.NOISE),  # (the frequency methods' channels' noise, too)
    ("info", 2),  # RLS: Num + j Den (re, im)
    ("log_s", 1),  # RLS: ln S (NaN: none yet)
    ("flux", tracking.FLUX),  # flux_pll's observer (tracking.flux_observer)
    ("ch_i", tracking.CHANNEL),  # frequency: the current's channel
    ("ch_v", tracking.CHANNEL),  # and the voltage's
    ("tracker", tracking.TRACKER),  # the speed law (tracking.speed_law)
    ("comb", tracking.COMB),  # the comb and canceller
    ("hist", tracking.COMB_SAMPLES),  # the comb's history
    ("model", tracking.MODEL),  # hybrid's model observer and fusion (tracking.model_observer)
)
_offsets: dict[str, int] = {}
_at = 0
for _name, _n in STATE_LAYOUT:
    _offsets[_name] = _at
    _at += _n
#: Offset of each block (numba reads these as constants).
OMEGA, VAR, LAST_T = _offsets["omega"], _offsets["var"], _offsets["last_t"]
LAST_DT = _offsets["last_dt"]
NOISE_A, NOISE_B = _offsets["noise_a"], _offsets["noise_b"]
INFO, LOG_S, FLUX = _offsets["info"], _offsets["log_s"], _offsets["flux"]
CH_I, CH_V, TRK = _offsets["ch_i"], _offsets["ch_v"], _offsets["tracker"]
COMB, HIST, MODEL = _offsets["comb"], _offsets["hist"], _offsets["model"]
#: Length of the state vector.
STATE = _at
#: Lengths of the blocks the loop writes back.
N_NOISE, N_CHANNEL, N_TRACKER, N_COMB, N_FLUX, N_MODEL = (
    tracking.NOISE,
    tracking.CHANNEL,
    tracking.TRACKER,
    tracking.COMB,
    tracking.FLUX,
    tracking.MODEL,
)
del _name, _n, _at

#: Parameter slots.
(
    P_GAIN,
    P_VAR_TAU,
    P_THR,
    P_NOISE_TAU,
    P_FLOOR_I2,
    P_FLOOR_V2,
    P_L,
    P_LAMBDA,
    P_NP,
    P_FILTER_T,
    P_FORGET_TAU,
    P_R,
    P_LD,
    P_LQ,
    P_OBS_RATE,
    P_PLL_BW,
    P_RLS,
    P_METHOD,
    P_OFF_TAU,
    P_BUDGET,
    P_BW_MIN,
    P_DEAD_TIME,
    P_VOLTAGE_DELAY,
) = range(23)
PARAM = 23
#: The per-sample steps the loop dispatches on (numba needs integer codes).
PAPER, FREQUENCY, FLUX_PLL, HYBRID = 0, 1, 2, 3
KERNEL_STEPS = {"paper": PAPER, "frequency": FREQUENCY, "flux_pll": FLUX_PLL, "hybrid": HYBRID}
#: method -> (step code, RLS flag), from the methods' declarations.
METHOD_CODES = {
    m.name: (KERNEL_STEPS[m.kernel_step], 1.0 if m.rls else 0.0) for m in METHODS.values()
}

#: Currents and voltages at or beyond this magnitude are rejected as invalid
#: (no drive measures 1e12 A or V; it keeps every product below overflow).
MAX_INPUT = 1e12
#: Steps longer than this [s] are treated as this long (no overflow in exp).
MAX_STEP = 1e6


#: numba is there and the environment (read at import) does not ask for numpy.
#: (numba is optional, and imported only when an estimator first asks: about
#: 60 MB of memory a process that never estimates is spared.)
_ENABLED: bool | None = (
    None
    if importlib.util.find_spec("numba") is not None
    and os.environ.get("SENSORLESS_KERNEL", "numba") != "numpy"
    else False
)


def enabled() -> bool:
    """numba imports and SENSORLESS_KERNEL (at import) does not ask for the numpy path."""
    global _ENABLED
    if _ENABLED is None:
        try:  # a broken numba install leaves the numpy and float paths, not an error
            import numba  # noqa: F401

            _ENABLED = True
        except Exception:
            _ENABLED = False
    return _ENABLED


def params_vector(motor, params, method: str) -> np.ndarray:
    """The PARAM vector of a motor, estimator parameters and method."""
    code, rls = METHOD_CODES[method]
    p = np.zeros(PARAM)
    p[P_GAIN] = params.law_gain(method)
    p[P_VAR_TAU] = params.variance_tau
    p[P_THR] = params.min_snr**2
    p[P_NOISE_TAU] = params.noise_tau
    p[P_FLOOR_I2] = params.min_current * params.min_current
    p[P_FLOOR_V2] = params.min_voltage * params.min_voltage
    p[P_L], p[P_LAMBDA], p[P_NP], p[P_R] = motor.L, motor.lambda_m, motor.n_p, motor.R
    p[P_LD], p[P_LQ] = motor.Ld, motor.Lq
    p[P_FILTER_T] = params.filter_T
    p[P_FORGET_TAU] = params.rls_memory(method)
    p[P_OFF_TAU] = params.offset_tau
    p[P_BUDGET] = params.noise_budget
    p[P_BW_MIN] = params.min_bandwidth
    p[P_DEAD_TIME] = params.dead_time_voltage
    p[P_VOLTAGE_DELAY] = params.voltage_delay
    p[P_OBS_RATE] = params.observer_rate
    p[P_PLL_BW] = params.pll_bandwidth
    p[P_RLS] = rls
    p[P_METHOD] = code
    return p


def _cmul(ar, ai, br, bi):
    """Python's complex product (a float operand is promoted to x + 0j first)."""
    return ar * br - ai * bi, ar * bi + ai * br


def _paper_regress(na, nb, dt, i1, i2, v1, v2, lambda_m, L, n_p, thr, tau, fl_i2, fl_v2):
    a_i = math.sqrt(i1 * i1 + i2 * i2)
    a_v = math.sqrt(v1 * v1 + v2 * v2)
    s = i2 * v1 - i1 * v2
    if a_i > 0 and a_v > 0:
        psi = s / a_i
        phi = psi / a_v
    else:
        psi = 0.0
        phi = 0.0
    phi = (phi * lambda_m - a_i * L) * n_p
    n_i, na = _noise(na, dt, i1, i2, tau, fl_i2)
    n_v, nb = _noise(nb, dt, v1, v2, tau, fl_v2)
    excited = (i1 * i1 + i2 * i2) > thr * n_i and (v1 * v1 + v2 * v2) > thr * n_v
    return psi, phi, excited, na, nb


def _law(omega, info_r, info_i, log_s, rls, gain, forget, dt, psi, phi, floor):
    """_law_step with _law_scalar (plain or RLS): (omega, excited, target, RLS state)."""
    excited = False
    target = 0.0
    g = 0.0
    if floor and phi != 0.0:
        tg = psi / phi
        gg = gain * (phi * phi)
        if abs(tg) < MAX_SPEED and math.isfinite(gg):
            excited, target, g = True, tg, gg
    if not rls:
        one_minus_decay = -math.expm1(-(g * dt))
        return (
            (1.0 - one_minus_decay) * omega + one_minus_decay * target,
            excited,
            target,
            (
                info_r,
                info_i,
                log_s,
            ),
        )
    a = math.exp(-dt / forget) if excited else 1.0
    # RLSMixin._weight_step
    phi2 = phi * phi if excited else 1.0
    if not excited:
        w = 0.0
    else:
        log_p = math.log(phi2) if phi2 > 0.0 else -math.inf
        if math.isnan(log_s):
            log_s = log_p
        else:
            b = math.exp(-dt / (0.25 * forget))
            log_s = b * log_s + (1.0 - b) * log_p
        w = math.exp(log_p - log_s)
    # a * info + (w * target + 1j * w), with Python's complex arithmetic
    re, im = _cmul(a, 0.0, info_r, info_i)
    jr, ji = _cmul(0.0, 1.0, w, 0.0)
    re += w * target + jr
    im += ji
    return re / im, excited, target, (re, im, log_s)


def _run(t, i_ab, v_ab, st, p, out, flags):
    """The per-sample loop; returns (n_nonfinite, n_bad_stamp, n_excited).

    ``out`` (5, n) receives omega, psi, phi, the variance and the rotor's electrical
    angle (flux_pll, hybrid; NaN for the others) after each sample, ``flags`` (2, n) accepted
    and excited (psi, phi and the flags
    zero where a sample is rejected); two arrays, not six, as the
    dispatcher's cost grows with the arguments. The state lives in local
    variables for the whole loop (written back at the end), so that the
    compiler keeps it in registers.
    """
    n = t.shape[0]
    omega, psi, phi, var_series, angle = out[0], out[1], out[2], out[3], out[4]
    accepted, excited = flags[0], flags[1]
    n_nonfinite = 0
    n_bad = 0
    n_exc = 0
    method = int(p[P_METHOD])
    rls = p[P_RLS] != 0.0
    gain, tau, thr, ntau = p[P_GAIN], p[P_VAR_TAU], p[P_THR], p[P_NOISE_TAU]
    fl_i2, fl_v2, L, lambda_m, n_p = p[P_FLOOR_I2], p[P_FLOOR_V2], p[P_L], p[P_LAMBDA], p[P_NP]
    filter_t, forget, R = p[P_FILTER_T], p[P_FORGET_TAU], p[P_R]
    ld_lq, rate_obs, wn = p[P_LD] - p[P_LQ], p[P_OBS_RATE], p[P_PLL_BW]
    w_hat, var, last = st[OMEGA], st[VAR], st[LAST_T]
    o = NOISE_A
    na = (st[o], st[o + 1], st[o + 2], st[o + 3], st[o + 4], st[o + 5], st[o + 6], st[o + 7])
    o = NOISE_B
    nb = (st[o], st[o + 1], st[o + 2], st[o + 3], st[o + 4], st[o + 5], st[o + 6], st[o + 7])
    o = CH_I
    ch_i = (st[o], st[o + 1], st[o + 2], st[o + 3], st[o + 4], st[o + 5])
    o = CH_V
    ch_v = (st[o], st[o + 1], st[o + 2], st[o + 3], st[o + 4], st[o + 5])
    o = TRK
    trk_a = (st[o], st[o + 1], st[o + 2], st[o + 3], st[o + 4], st[o + 5], st[o + 6])
    trk_b = (st[o + 7], st[o + 8], st[o + 9], st[o + 10], st[o + 11], st[o + 12], st[o + 13])
    trk = trk_a + trk_b + (st[o + 14], st[o + 15])
    cb = (st[COMB], st[COMB + 1], st[COMB + 2], st[COMB + 3], st[COMB + 4])
    hist = st[HIST : HIST + tracking.COMB_SAMPLES]  # a view: the comb writes it in place
    off_tau, budget, bw_min, u_dt = p[P_OFF_TAU], p[P_BUDGET], p[P_BW_MIN], p[P_DEAD_TIME]
    info_r, info_i, log_s = st[INFO], st[INFO + 1], st[LOG_S]
    o = FLUX
    fx_a = (st[o], st[o + 1], st[o + 2], st[o + 3], st[o + 4], st[o + 5], st[o + 6])
    fx_b = (st[o + 7], st[o + 8], st[o + 9], st[o + 10], st[o + 11], st[o + 12], st[o + 13])
    fx_c = (st[o + 14], st[o + 15], st[o + 16], st[o + 17], st[o + 18], st[o + 19])
    fx = fx_a + fx_b + fx_c + (st[o + 20], st[o + 21])
    o = MODEL
    mo_a = (st[o], st[o + 1], st[o + 2], st[o + 3], st[o + 4], st[o + 5], st[o + 6], st[o + 7])
    mo_b = (st[o + 8], st[o + 9], st[o + 10], st[o + 11], st[o + 12], st[o + 13], st[o + 14])
    mo_c = (st[o + 15], st[o + 16], st[o + 17], st[o + 18], st[o + 19], st[o + 20], st[o + 21])
    mo_d = (st[o + 22], st[o + 23], st[o + 24], st[o + 25])
    mo = mo_a + mo_b + mo_c + mo_d
    # the rotor angle the method holds (flux_pll's PLL, once its flux is there), less
    # omega_e times the part of the voltage's delay its step does not place
    delay, last_dt = p[P_VOLTAGE_DELAY], st[LAST_DT]
    lead = n_p * _angle_lead(delay, last_dt)
    ang = fx[FX_THETA] - lead * w_hat if method == FLUX_PLL and fx[FX_X_HAVE] != 0.0 else math.nan
    if method == HYBRID and mo[MO_HAVE] != 0.0:
        ang = mo[MO_THETA] - lead * w_hat
    for k in range(n):
        tk = t[k]
        a, b = i_ab[k, 0], i_ab[k, 1]
        c, d = v_ab[k, 0], v_ab[k, 1]
        if not (
            math.isfinite(tk)
            and abs(a) < MAX_INPUT
            and abs(b) < MAX_INPUT
            and abs(c) < MAX_INPUT
            and abs(d) < MAX_INPUT
        ):
            n_nonfinite += 1
        elif not math.isnan(last) and not tk > last:
            n_bad += 1
        else:
            dt = 0.0 if math.isnan(last) else tk - last
            h = min(dt, MAX_STEP)
            if dt > 0.0:
                last_dt = dt
                lead = n_p * _angle_lead(delay, dt)
            if method == FREQUENCY:  # regression and law in one step (tracking/frontend.py)
                w, exc, ps, _, _, ch_i, ch_v, na, nb, trk, cb = _frequency(
                    ch_i,
                    ch_v,
                    na,
                    nb,
                    trk,
                    hist,
                    cb,
                    dt,
                    a,
                    b,
                    c,
                    d,
                    filter_t,
                    off_tau,
                    n_p,
                    thr,
                    ntau,
                    fl_i2,
                    fl_v2,
                    gain,
                    budget,
                    bw_min,
                    rls,
                    forget,
                )
                ph = 1.0 if exc else 0.0
                target = ps
            elif method == HYBRID:  # frequency, the model observer and their fusion
                w, exc, ps, _, _, ch_i, ch_v, na, nb, trk, cb, mo = _hybrid(
                    ch_i,
                    ch_v,
                    na,
                    nb,
                    trk,
                    hist,
                    cb,
                    dt,
                    a,
                    b,
                    c,
                    d,
                    filter_t,
                    off_tau,
                    n_p,
                    thr,
                    ntau,
                    fl_i2,
                    fl_v2,
                    gain,
                    budget,
                    bw_min,
                    mo,
                    R,
                    p[P_LD],
                    p[P_LQ],
                    lambda_m,
                    u_dt,
                    delay,
                )
                ph = 1.0 if exc else 0.0
                target = ps
                ang = mo[MO_THETA] - lead * w
            elif method == FLUX_PLL:  # observer, PLL and speed law in one step
                w, ps, exc, _, fx, trk = _flux_pll(
                    fx,
                    trk,
                    dt,
                    a,
                    b,
                    c,
                    d,
                    L,
                    R,
                    lambda_m,
                    ld_lq,
                    rate_obs,
                    wn,
                    n_p,
                    off_tau,
                    ntau,
                    fl_i2,
                    u_dt,
                    delay,
                    gain,
                    budget,
                    bw_min,
                )
                ph = 1.0 if exc else 0.0  # psi is 0 where the PLL gave no rate
                target = ps
                ang = fx[FX_THETA] - lead * w if fx[FX_X_HAVE] != 0.0 else math.nan
            else:
                ps, ph, fl, na, nb = _paper_regress(
                    na, nb, dt, a, b, c, d, lambda_m, L, n_p, thr, ntau, fl_i2, fl_v2
                )
                w, exc, target, rs = _law(
                    w_hat, info_r, info_i, log_s, rls, gain, forget, h, ps, ph, fl
                )
                info_r, info_i, log_s = rs
            if exc:
                x = h / tau
                e = target - w
                var = var * math.exp(-x) - math.expm1(-x) * (e * e)
                n_exc += 1
            w_hat = w
            last = tk
            psi[k] = ps
            phi[k] = ph
            accepted[k] = True
            excited[k] = exc
        omega[k] = w_hat
        var_series[k] = var
        angle[k] = ang
    st[OMEGA], st[VAR], st[LAST_T], st[LAST_DT] = w_hat, var, last, last_dt
    for j in range(N_NOISE):
        st[NOISE_A + j] = na[j]
        st[NOISE_B + j] = nb[j]
    for j in range(N_CHANNEL):
        st[CH_I + j] = ch_i[j]
        st[CH_V + j] = ch_v[j]
    for j in range(N_TRACKER):
        st[TRK + j] = trk[j]
    for j in range(N_COMB):
        st[COMB + j] = cb[j]
    st[INFO], st[INFO + 1], st[LOG_S] = info_r, info_i, log_s
    for j in range(N_FLUX):
        st[FLUX + j] = fx[j]
    for j in range(N_MODEL):
        st[MODEL + j] = mo[j]
    return n_nonfinite, n_bad, n_exc


_compiled = None


def kernel():
    """The compiled loop (compiled, or loaded from the disk cache, on first call)."""
    global _compiled
    if _compiled is None:
        from numba import njit

        opts = {"cache": _drop_stale_cache(), "error_model": "numpy", "nogil": True}
        g = globals()
        # the tracking steps call each other by name, across tracking's modules: compile
        # copies of them bound to one namespace of their own (the modules' names merged),
        # where each name is the compiled one (the modules' functions stay plain Python
        # for the float path: a call into numba from Python costs more than the step)
        t = {}
        for module in tracking.SOURCE_MODULES:
            t.update(vars(module))
        for name in tracking.COMPILED:
            f = t[name]
            t[name] = types.FunctionType(f.__code__, t, f.__name__, f.__defaults__)
        for name in tracking.COMPILED:
            t[name] = njit(**opts)(t[name])
        g["_noise"] = t["noise_step"]
        g["_frequency"] = t["frequency_step"]
        g["_flux_pll"] = t["flux_pll_step"]
        g["_hybrid"] = t["hybrid_step"]
        g["_angle_lead"] = t["angle_lead"]
        for name in ("_cmul", "_paper_regress", "_law"):
            g[name] = njit(**opts)(g[name])
        _compiled = njit(**opts)(_run)
    return _compiled


def _source_files() -> list:
    """The files whose code the kernel compiles: this one and tracking's modules."""
    from pathlib import Path

    return [Path(__file__).resolve()] + [
        Path(m.__file__).resolve() for m in tracking.SOURCE_MODULES
    ]


def _source_digest() -> str:
    """SHA-256 of every file the kernel compiles (:func:`_source_files`) as on disk now."""
    import hashlib

    try:
        text = b"".join(f.read_bytes() for f in _source_files())
    except OSError:  # sources not readable (an archive): nothing to compare
        return ""
    return hashlib.sha256(text).hexdigest()


#: The sources as imported: taken at import, not at the first compilation, so that
#: a file edited while a process runs cannot stamp that process's stale compilation
#: as current (seen: a cache compiled from the old tracking.py under the new digest).
_IMPORTED_DIGEST = _source_digest()


def _drop_stale_cache() -> bool:
    """Numba keys a cached function on its own file only: the kernel's cache would
    outlive a change of a tracking module, whose steps it inlines. Drop every cached
    function of those files then. False: the sources changed since this process
    imported them, and the disk cache must be neither read nor written (compile in
    memory)."""
    digest = _IMPORTED_DIGEST
    if _source_digest() != digest:
        return False
    files = _source_files()
    stamp = files[0].parent / "__pycache__" / "kernels.source-digest"
    try:
        if stamp.is_file() and stamp.read_text() == digest:
            return True
        for src in files:
            for f in (src.parent / "__pycache__").glob(f"{src.stem}.*.nb[ic]"):
                f.unlink()
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # a read-only install: numba then compiles in memory or elsewhere
        pass
    return True


def run(t, i_ab, v_ab, st, p):
    """Run the kernel over samples; (omega, psi, phi, accepted, excited, variance,
    angle, n_nonfinite, n_bad_stamp, n_excited). ``st`` is updated in place."""
    n = t.shape[0]
    out = np.zeros((5, n))
    flags = np.zeros((2, n), dtype=np.bool_)
    counts = kernel()(
        np.ascontiguousarray(t, dtype=np.float64),
        np.ascontiguousarray(i_ab, dtype=np.float64),
        np.ascontiguousarray(v_ab, dtype=np.float64),
        st,
        p,
        out,
        flags,
    )
    return out[0], out[1], out[2], flags[0], flags[1], out[3], out[4], *counts


def warm_up() -> bool:
    """Compile (or load) the kernel now, on a few samples of every method; False without it."""
    if not enabled():
        return False
    t = np.arange(3, dtype=float)
    x = np.ones((3, 2))
    for code in KERNEL_STEPS.values():
        p = np.ones(PARAM)
        p[P_METHOD] = code
        st = np.zeros(STATE)
        st[LAST_T] = np.nan
        st[LOG_S] = np.nan
        st[TRK : TRK + tracking.TRACKER] = tracking.fresh_tracker(0.0)
        st[MODEL : MODEL + tracking.MODEL] = tracking.fresh_model(0.0, 1.0)
        run(t, x, x, st, p)
    return True
