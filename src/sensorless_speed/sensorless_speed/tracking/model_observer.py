"""``hybrid``: the parameter-free rate of ``frequency``, corrected by a model-based flux
observer where the two disagree beyond their noise. Equations: :func:`model_step` (the
observer), :func:`hybrid_step` (the fusion); why and what it measured: docs/tracking.md.

Why: the parameter-free rate is unbiased in steady state and needs only n_p, but its
positive-sequence filters and type-2 law lag an abrupt change of the acceleration (a
ramp's corner) at low speed, where their bandwidth is a fraction of |omega_e|, and on
MTPA a torque step turns the current vector in the rotor frame (its rotation rate is
not the rotor's while the torque changes). A flux observer given R, L_d, L_q and
lambda_m has neither limit: the current's own flux is taken out of the stator flux, and
its speed loop is as fast as its model allows. Its weakness is the parameter-free
rate's strength: a voltage the model does not know (a dead-time voltage not given,
sensor offsets, a wrong R) turns its angle, most where the back-EMF is small, and its
loop's bandwidth makes it noisier. So the model carries the estimate only where the
two disagree by more than the noise of their steady-state disagreement, and only
where the model can be trusted: with current well above its noise, and with the
voltage it is unsure of small against its back-EMF.
"""

from __future__ import annotations

import math

from .constants import (
    BIAS_RADIANS,
    BW_FRACTION,
    FAST_MIN,
    MODEL_ANGLE,
    MODEL_BANDWIDTH,
    MODEL_CURRENT,
    MODEL_FRACTION,
    MODEL_SIGMAS,
    MODEL_SPEEDUP,
)
from .flux_observer import dead_time_sign, step_place
from .frontend import NOISE, frequency_step, fresh_noise, noise_step
from .speed_law import TR_ALPHA, TR_FAST_ALPHA, TR_LOG_BW, TR_RATE_NOISE

#: hybrid's observer and fusion state, a tuple of floats; its slots, in order (then the
#: current's noise state, :func:`noise_step`):
(
    MO_PSI_D,  # the stator flux in the estimated rotor frame [Wb]
    MO_PSI_Q,
    MO_THETA,  # the estimated rotor angle [rad electrical]
    MO_OMEGA,  # the speed loop's integrator [rad/s electrical]
    MO_EPS,  # its angle error, filtered at the loop's bandwidth [rad]
    MO_I_RE,  # the previous sample's current [A]
    MO_I_IM,
    MO_V_RE,  # and voltage [V]
    MO_V_IM,
    MO_HAVE,  # 1 once there is a previous sample
    MO_BIAS,  # b: the parameter-free law minus the model, in steady state [rad/s]
    MO_DIFF,  # the disagreement d = w_m + b - w_f, filtered [rad/s]
    MO_SPREAD,  # its steady-state variance [(rad/s)^2] (inf: none yet)
    MO_LEARNT,  # bias time constants learnt [-]
    MO_WEIGHT,  # the model's weight c [-]
    MO_MODEL,  # the model's speed [rad/s mechanical]
    MO_RESIDUAL,  # the voltage the flux correction supplies along d, filtered [V]
    MO_RESIDUAL_LEARNT,  # its time constants learnt under current [-]
    MO_NOISE,  # the first of the current's noise state's NOISE slots
) = range(19)
MODEL = MO_NOISE + NOISE
#: 12 / pi^1.5: the phases' sign uncertainty over a period times |i| / sigma
#: (:func:`mean_sign_uncertainty`).
MEAN_SIGN_SPREAD = 12.0 / math.pi**1.5


def fresh_model(w_e: float, lambda_m: float) -> tuple:
    """hybrid's state before any sample: the flux at lambda_m on the d axis, the speed
    loop at w_e [rad/s electrical], nothing learnt."""
    head = (lambda_m, 0.0, 0.0, w_e, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    return head + (0.0, 0.0, math.inf, 0.0, 0.0, w_e, 0.0, 0.0) + fresh_noise()


def model_bandwidth(w_e):
    """Natural frequency w_o of the model observer's speed loop [rad/s]:
    max(MODEL_BANDWIDTH, MODEL_FRACTION |omega_e|)."""
    return max(MODEL_BANDWIDTH, MODEL_FRACTION * abs(w_e))


def fade(x, lo_hi):
    """0 below lo_hi[0], 1 above lo_hi[1], linear between."""
    lo, hi = lo_hi
    return min(max((x - lo) / (hi - lo), 0.0), 1.0)


def mean_sign_uncertainty(i_mag, noise):
    """The phases' sign uncertainty (over three phases, the variance 1 - erf^2 of each
    sign whose mean :func:`dead_time_sign` takes) averaged over an electrical
    period for a current of magnitude ``i_mag`` [A] in noise of complex power ``noise``:
    each phase crosses zero twice a period, and integrating 1 - erf^2 across a crossing
    gives 3 (sqrt 2 / pi) C sigma / |i| = (12 / pi^1.5) sigma / |i|, C = 2 sqrt(2 / pi)
    the integral of 1 - erf(u)^2 over the line, sigma^2 = noise / 2 (exact for |i| well
    above sigma: 0.4 % at |i| = 20 sigma); at most 3."""
    if not noise < math.inf or noise <= 0.0:
        return 3.0
    sigma = math.sqrt(0.5 * noise)
    if i_mag * 3.0 <= MEAN_SIGN_SPREAD * sigma:
        return 3.0
    return MEAN_SIGN_SPREAD * sigma / i_mag


def model_step(mo, dt, i1, i2, v1, v2, R, Ld, Lq, lambda_m, n_p, u_dt, ntau, fl_i2, w_free, delay):
    """One sample of the model observer: (speed [rad/s mechanical], the current's weight
    c_i, the voltage's weight c_u, whether the model's voltage is off, state).

    The reduced-order observer of Hinkkanen, Saarakkala, Awan, Molsa and Tuovinen
    ("Observers for sensorless synchronous motor drives: framework for design and
    analysis", IEEE Trans. Ind. Appl. 54(6), 2018; motulator's sensorless observer) in
    the estimated rotor frame (angle theta, speed omega_c), with the paper's sensorless
    gain k_2 = k_1:

        e       = L_d i_d + lambda_m + j L_q i_q - psi      (flux error)
        psi_a   = lambda_m + (L_d - L_q) conj(i)            (auxiliary flux)
        eps     = -Im(e / psi_a)                            (angle error [rad])
        omega_c = omega_i + 2 w_o eps,  d omega_i/dt = w_o^2 eps
        d psi/dt = u - R i - j omega_c psi + k_1 (e + (psi_a / conj psi_a) conj e)
        d theta/dt = omega_c,  k_1 = R (1/L_d + 1/L_q) / 4 + 0.2 |omega_i|

    discretised as motulator does: the correction at the sample, then the hold
    equivalent over the step (the voltage constant in stator coordinates, the resistive
    drop in the observer's), from the previous sample's current and the voltage the
    recorded ones place in the step (:func:`hold_fraction` of ``delay``, the recorded
    voltage's delay: their mean for point samples, the previous one for a reference
    held over the period after its stamp, as motulator's). The voltage is the recorded
    reference less the dead-time voltage u_dt times the phase currents' expected signs
    (:func:`dead_time_sign`). w_o is :func:`model_bandwidth`; the speed is omega_i + 2 w_o
    (eps filtered at w_o), over n_p: omega_c without the loop's lag, and less noisy.

    The weights. c_i fades from 0 to 1 as |i| rises through MODEL_CURRENT times the
    current's noise RMS (its noise measured as the frequency methods measure it, but
    rising no faster than it falls, so that a torque step's second differences do not
    count as noise): below, the observer follows the parameter-free rate (omega_i = n_p
    w_free) instead of drifting from it. c_u fades from 1 to 0 as the voltage the model
    is unsure of, over its back-EMF |omega_i psi_a|, rises through MODEL_ANGLE: the angle
    by which that voltage turns its flux. That voltage is what the flux correction
    supplies along d (k_1 Re(e + ...), over BIAS_RADIANS electrical radians, measured
    under current: a dead-time voltage not given, a wrong R), plus u_dt times the root of
    the phases' sign uncertainty over a period (:func:`mean_sign_uncertainty`: the dead
    time of a phase whose current is within its noise is not known). c_u is 0 until the
    first has been measured over three of its time constants; "off" is the first alone
    beyond MODEL_ANGLE.
    """
    pd, pq, th, wi, ef, pir, pii, pvr, pvi, have = mo[:10]
    tail = mo[10:15]  # the fusion's slots, handed through
    wm = mo[MO_MODEL]
    du = mo[MO_RESIDUAL]
    du_learnt = mo[MO_RESIDUAL_LEARNT]
    ns = mo[18:]  # MO_NOISE on
    # symmetric (up = 1): a torque step's second differences must not raise it at once
    noise, ns = noise_step(ns, dt, i1, i2, ntau, fl_i2, wi * min(dt, 1e6), 1.0)
    ci = 0.0
    cu = 0.0
    off = False
    if noise < math.inf and noise > 0.0:
        ci = fade(math.sqrt((i1 * i1 + i2 * i2) / noise), MODEL_CURRENT)
    if ci == 0.0:
        wi = n_p * w_free
        ef = 0.0
    if have != 0.0 and dt > 0.0:
        # the step's place (as flux_step's): its voltage; the current its correction
        # takes, that much later than the previous sample (between the two samples: the
        # observer's state is at the step's start)
        f, rest, g = step_place(delay, dt)
        ur, ui = pvr + f * (v1 - pvr), pvi + f * (v2 - pvi)
        rest = min(rest, 1.0)
        cir, cii = pir + rest * (i1 - pir), pii + rest * (i2 - pii)
        if u_dt > 0.0:  # the phases' signs where the step's voltage is
            sr, si = dead_time_sign(pir, pii, noise)
            s1r, s1i = dead_time_sign(i1, i2, noise)
            ur -= u_dt * (sr + g * (s1r - sr))
            ui -= u_dt * (si + g * (s1i - si))
        co, sn = math.cos(th), math.sin(th)
        i_d = co * cir + sn * cii
        i_q = co * cii - sn * cir
        u_d = co * ur + sn * ui
        u_q = co * ui - sn * ur
        # the flux error and the auxiliary flux psi_a = lambda_m + (L_d - L_q) conj(i)
        er = Ld * i_d + lambda_m - pd
        ei = Lq * i_q - pq
        ar = lambda_m + (Ld - Lq) * i_d
        ai = (Lq - Ld) * i_q
        a2 = ar * ar + ai * ai
        eps = 0.0
        kr = ki = 0.0
        if a2 > 0.0:
            eps = (er * ai - ei * ar) / a2
            # (psi_a / conj psi_a) conj e
            qr = (ar * ar - ai * ai) / a2
            qi = 2.0 * ar * ai / a2
            kr = qr * er + qi * ei
            ki = qi * er - qr * ei
        w_o = model_bandwidth(wi)
        k1 = 0.25 * R * (1.0 / Ld + 1.0 / Lq) + 0.2 * abs(wi)
        wc = wi + 2.0 * w_o * eps
        h = min(dt, 1e6)
        # correct, then predict over the step by the hold equivalent (the voltage constant
        # in stator coordinates, the resistive drop in the observer's): psi <- Phi (psi +
        # h (u + k_1 (e + ...))) - Gamma R i, Phi = exp(-j wc h), Gamma = (1 - Phi) / (j wc)
        x = wc * h
        fr, fi = math.cos(x), -math.sin(x)
        if x * x > 1e-12:
            gr, gi = -fi / wc, -(1.0 - fr) / wc
        else:
            gr, gi = h, -0.5 * x * h
        cd_ = pd + h * (u_d + k1 * (er + kr))
        cq_ = pq + h * (u_q + k1 * (ei + ki))
        pd = fr * cd_ - fi * cq_ - R * (gr * i_d - gi * i_q)
        pq = fi * cd_ + fr * cq_ - R * (gi * i_d + gr * i_q)
        th = (th + x) % (2.0 * math.pi)
        wi += h * w_o * w_o * eps
        ef += -math.expm1(-h * w_o) * (eps - ef)
        xb = h * abs(wi) / BIAS_RADIANS
        if ci > 0.0:
            # the d-axis voltage the correction supplies, k_1 (e + ...) along d, over
            # BIAS_RADIANS electrical radians (under current: the dead time acts along it)
            du += -math.expm1(-xb) * (k1 * (er + kr) - du)
            du_learnt += xb
        wm = (wi + 2.0 * w_o * ef) / n_p
        back_emf = abs(wi) * math.sqrt(a2)
        if back_emf > 0.0 and du_learnt > 3.0:
            # the voltage the model is not sure of: what its correction supplies, and
            # the dead-time voltage of the phases whose sign is uncertain
            q = mean_sign_uncertainty(math.sqrt(pir * pir + pii * pii), noise)
            du_all = abs(du) + u_dt * math.sqrt(q)
            cu = 1.0 - fade(du_all / back_emf, MODEL_ANGLE)
            off = fade(abs(du) / back_emf, MODEL_ANGLE) == 1.0
        if not (math.isfinite(pd) and math.isfinite(pq) and math.isfinite(wm)):
            # a degenerate input: the observer starts again from the magnet's flux
            pd, pq, ef, wi, wm = lambda_m, 0.0, 0.0, n_p * w_free, w_free
    head = (pd, pq, th, wi, ef, i1, i2, v1, v2, 1.0)
    return wm, ci, cu, off, head + tail + (wm, du, du_learnt) + ns


def hybrid_step(
    ch_i,
    ch_v,
    n_i,
    n_v,
    tr,
    hist,
    cb,
    dt,
    i1,
    i2,
    v1,
    v2,
    p_filter_t,
    p_off_tau,
    n_p,
    thr,
    ntau,
    floor_i2,
    floor_v2,
    gain,
    budget,
    bw_min,
    mo,
    R,
    Ld,
    Lq,
    lambda_m,
    u_dt,
    delay,
):
    """One sample of ``hybrid``: ``frequency`` (:func:`frequency_step`: its law's speed
    w_f), the model observer (:func:`model_step`: w_m, weights c_i and c_u), fused:

        d = w_m + b - w_f, filtered at 3 w_o               (the disagreement)
        k = c_i c_u fade(w_o / w_fast, MODEL_SPEEDUP)       (trust, and need)
        c = k fade(|d| / sigma_d, MODEL_SIGMAS)             (the model's weight)
        omega_hat = w_f + c d

    w_fast = max(BW_FRACTION |omega_e|, FAST_MIN) is the parameter-free fast law's
    bandwidth: an acceleration change a leaves that law a / w_fast behind and the model
    a / w_o, so the model is needed only where it is several times faster (low speed;
    at high speed its noise would cost more than it corrects). Where c = 1 the law is
    moved towards the estimate by what d exceeds MODEL_SIGMAS[1] sigma_d (its speeds; its
    accelerations as far towards the model's, w_o^2 eps / n_p), so that it leaves the
    transient from there, not from where its lag had left it (its channels' centre
    follows it), while a noise spike just beyond the bound moves it by no more than its
    excess.

    b, the model's bias against the law, is learnt where the model would be used whole
    (k = 1) and is not (c = 0), over BIAS_RADIANS electrical radians; sigma_d^2, the
    spread of d there, once b has settled (three of its time constants), as the running
    mean and then over ten of b's time constants (each sample's d^2 clipped at
    9 sigma_d^2), never below the law's own noise 1.25 R dt w_s (its rates' noise R and
    bandwidth w_s: the disagreement cannot be told below it). The weight is 0 until b
    has settled over four time constants, and after the model's voltage was off
    (:func:`model_step`) it must settle again.

    In steady state d is noise, c = 0 and omega_hat is ``frequency``'s estimate, sample
    for sample; without a trusted model (no current, a voltage the model is unsure of)
    too. At a ramp's corner the law's acceleration carries it past the speed (a /
    w_fast), and after a torque step the rate of the turned current drags it; the model
    is unaffected by either and carries the estimate until the law, moved with it,
    agrees again.

    Returns (omega_hat, excited, rate z, variance R, bandwidth, channel i, channel v,
    noise i, noise v, tracker, comb, model state) like :func:`frequency_step`.
    """
    w_f, exc, z, var, bw, ch_i, ch_v, n_i, n_v, tr, cb = frequency_step(
        ch_i,
        ch_v,
        n_i,
        n_v,
        tr,
        hist,
        cb,
        dt,
        i1,
        i2,
        v1,
        v2,
        p_filter_t,
        p_off_tau,
        n_p,
        thr,
        ntau,
        floor_i2,
        floor_v2,
        gain,
        budget,
        bw_min,
        False,
        0.0,
    )
    w_m, ci, cu, off, mo = model_step(
        mo,
        dt,
        i1,
        i2,
        v1,
        v2,
        R,
        Ld,
        Lq,
        lambda_m,
        n_p,
        u_dt,
        ntau,
        floor_i2,
        w_f,
        delay,
    )
    b, df, s2, learnt = mo[10:14]
    c = 0.0
    w = w_f
    if dt > 0.0:
        h = min(dt, 1e6)
        w_e = n_p * w_f
        w_o = model_bandwidth(mo[MO_OMEGA])
        df += -math.expm1(-h * 3.0 * w_o) * (w_m + b - w_f - df)
        trust = ci * cu
        # where the law's own fast bandwidth comes near the model's, the model is not needed
        w_fast = max(BW_FRACTION * abs(w_e), FAST_MIN, bw_min)
        k = trust * fade(w_o / w_fast, MODEL_SPEEDUP)
        if off and ci > 0.0:
            learnt = 0.0  # the model's voltage is off: it earns its weight again once it is not
        # the spread of the disagreement, at least the law's own noise (1.25 R dt w_s)
        floor = 1.25 * tr[TR_RATE_NOISE] * h * math.exp(tr[TR_LOG_BW])
        spread = max(s2, floor) if floor == floor else s2
        if spread < math.inf and learnt > 4.0 and k > 0.0:
            c = k * (fade(abs(df) / math.sqrt(spread), MODEL_SIGMAS) if spread > 0.0 else 1.0)
        w = w_f + c * df
        if c == 1.0 and spread > 0.0:
            # the model carries the estimate whole: the law is moved towards it by what
            # the disagreement exceeds MODEL_SIGMAS[1] sigma_d (its speeds; its
            # accelerations as far towards the model's, w_o^2 eps / n_p), so that it
            # leaves the transient from there and not from where its lag had left it,
            # while a noise spike just beyond the bound moves it by no more than its excess
            edge = MODEL_SIGMAS[1] * math.sqrt(spread)
            excess = df - edge if df > 0.0 else df + edge
            f = excess / df
            a_m = w_o * w_o * mo[MO_EPS] / n_p
            al = tr[TR_ALPHA] + f * (a_m - tr[TR_ALPHA])
            af = tr[TR_FAST_ALPHA] + f * (a_m - tr[TR_FAST_ALPHA])
            tr = (tr[0] + excess, al) + tr[2:8] + (tr[8] + excess, af) + tr[10:]
            df -= excess
        if c == 0.0 and k == 1.0 and w_e != 0.0:
            x = h * abs(w_e) / BIAS_RADIANS
            b += -math.expm1(-x) * (w_f - w_m - b)
            learnt += x
            if learnt > 3.0:  # b has settled: the spread of what is left
                if s2 == math.inf:
                    s2 = df * df
                else:
                    # a running mean at first, then over ten bias time constants
                    gs = max(-math.expm1(-0.1 * x), x / max(learnt - 3.0, x))
                    s2 += min(gs, 1.0) * (min(df * df, 9.0 * s2) - s2)
        if not (math.isfinite(b) and math.isfinite(df) and math.isfinite(w)):
            b, df, s2, learnt, c, w = 0.0, 0.0, math.inf, 0.0, 0.0, w_f
    mo = mo[:10] + (b, df, s2, learnt, c) + mo[15:]
    return w, exc, z, var, bw, ch_i, ch_v, n_i, n_v, tr, cb, mo


#: The functions of this module that the kernel compiles.
COMPILED = ("model_bandwidth", "fade", "mean_sign_uncertainty", "model_step", "hybrid_step")
