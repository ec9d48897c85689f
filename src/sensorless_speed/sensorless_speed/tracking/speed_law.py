"""The type-2 speed law of the tracking methods, and its bandwidth from the signals.

Speed law (type 2): an alpha-beta tracker of speed and acceleration,

    predict  omega_p = omega_hat + alpha_hat dt
    residual e = z - (omega_p - alpha_hat d)         (z is d seconds old)
    correct  omega_hat = omega_p + g e,   alpha_hat = alpha_hat + h e / dt,
    g = 1 - p^2,  h = (1 - p)^2,  p = exp(-w_b dt),

whose closed loop has a double pole at p: critically damped with bandwidth
w_b [1/s], stable for any w_b dt, and of type 2: a constant acceleration
leaves no steady error (the filter's delay included). Samples whose signals
are all within their noise hold omega_hat (alpha_hat decays by p).

Bandwidth from the signals (no ``estimator.gain``). The rate's noise R per
sample is measured from the rates themselves (:func:`rate_noise`). Two
alpha-beta laws run on the same rates:

- the fast law at w_f = BW_FRACTION |omega_e| (at least FAST_MIN, ``min_bandwidth``): fast
  enough for any transient the drive makes, and below omega_e, where the
  6k +- 1 harmonics and the negative sequence sit;
- the slow law at the widest bandwidth whose noise stays within a fraction
  ``noise_budget`` of the speed. The output noise of the law for a white
  measurement is 5/4 R dt w (the noise-equivalent bandwidth of
  (2 w s + w^2) / (s + w)^2), so

      w_s = (noise_budget |omega|)^2 / (1.25 R dt),   min_bandwidth <= w_s <= w_f,

  smoothed in the log domain over BW_SMOOTH of its own time constants.

The output is the slow law, kept within TUBE standard deviations of the fast
law's noise (sigma_f^2 = 1.25 R dt w_f) around the fast estimate: in steady
state it has the slow law's noise, in a transient it follows the fast law
as soon as it falls behind by more than that noise explains (the bandwidth
reported is then w_f). The one tuning value is dimensionless (a relative
noise) and every limit is in electrical radians, so one default serves a
30-uH robot-joint motor at 20 kHz and a 2.2-kW machine at 4 kHz. An explicit
``estimator.gain`` fixes the bandwidth of one law (no fast law; for
``frequency_rls`` the fast law at ``gain`` still guards the line fit).

``frequency_rls``: the same front end and measurement, solved by exponentially
weighted least squares of a straight line through the rates (speed and
acceleration: type 2 as well) in place of the slow law, weights 1/R (R measured), memory
forgetting_tau (auto: RLS_TIME_CONSTANTS / w_s), kept as weighted means and centred
moments (:func:`rls_line`).
"""

from __future__ import annotations

import math

from .constants import (
    BW_FRACTION,
    BW_SMOOTH,
    EXP_LOG_CHI2,
    RLS_TIME_CONSTANTS,
    TUBE,
)

#: The tracker's state, a tuple of floats; its slots, in order:
(
    TR_OMEGA,  # the output (slow law's) speed [rad/s mechanical]
    TR_ALPHA,  # its acceleration [rad/s^2]
    TR_LOG_BW,  # ln of the slow law's smoothed bandwidth w_s [ln 1/s]; NaN: none yet
    TR_RLS_W,  # the RLS line's sums: total weight W,
    TR_RLS_TBAR,  # mean time,
    TR_RLS_ZBAR,  # mean rate,
    TR_RLS_STT,  # centred second moments Stt
    TR_RLS_STZ,  # and Stz
    TR_FAST_OMEGA,  # the fast law's speed [rad/s] (the channels' centre)
    TR_FAST_ALPHA,  # and acceleration [rad/s^2]
    TR_RATE_NOISE,  # the rates' measured noise variance R [(rad/s)^2]
    TR_BANDWIDTH,  # the bandwidth in use [1/s]
    TR_RATE_1,  # the last rate
    TR_RATE_2,  # the one before
    TR_LOG_D2,  # log-mean of their second difference
    TR_D2_WEIGHT,  # and its weight (-1: no rate yet, -0.5: one)
) = range(16)
TRACKER = TR_D2_WEIGHT + 1


def fresh_tracker(omega0: float) -> tuple:
    """Tracker state starting from omega0 [rad/s]."""
    rls_sums = (0.0, 0.0, 0.0, 0.0, 0.0)
    return (omega0, 0.0, math.nan, *rls_sums, omega0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0)


def alpha_beta(omega, alpha, h, z, delay, w):
    """One step of the alpha-beta tracker of bandwidth w (module docstring)."""
    p = math.exp(-w * h)
    if w * h > 1.0:  # a gap longer than the memory: no extrapolation across it
        alpha = 0.0
    omega_p = omega + alpha * h
    e = z - (omega_p - alpha * delay)
    omega = omega_p + (1.0 - p * p) * e
    if h > 0.0:
        alpha += (1.0 - p) * (1.0 - p) * e / h
    return omega, alpha


def rate_noise(tr, h, z, var, ntau):
    """The rate's noise variance per sample, measured: (R, new z1, z2, log-mean, weight).

    A geometric mean over ``noise_tau`` of (z[k] - 2 z[k-1] + z[k-2])^2 / 6, the
    white-noise power of the rates (a constant acceleration leaves no second
    difference), corrected to a mean by EXP_LOG_CHI2; it counts everything the
    rates carry at high frequency (PWM, quantisation, dead time), which the SNR
    model R of :func:`fuse` does not. Until three rates are in, the model's R.
    """
    z1, z2, lacc, lw = tr[TR_RATE_1], tr[TR_RATE_2], tr[TR_LOG_D2], tr[TR_D2_WEIGHT]
    if lw == -1.0:  # the first rate
        return var, z, z2, 0.0, -0.5
    if lw == -0.5:  # the second
        return var, z, z1, 0.0, 0.0
    d2 = z - 2.0 * z1 + z2
    g = -math.expm1(-h / ntau)
    lacc = (1.0 - g) * lacc + g * math.log(max(d2 * d2 / 6.0, 1e-300))
    lw = (1.0 - g) * lw + g
    r = math.exp(lacc / lw) * EXP_LOG_CHI2 if lw > 0.0 else var
    return r, z, z1, lacc, lw


def bandwidths(tr, h, r, budget, bw_min, n_p, fast_min):
    """(slow w_s, fast w_f, new log w_s) of the automatic law for rate noise r; the
    fast law at least ``fast_min`` [1/s]."""
    log_bw = tr[TR_LOG_BW]
    speed = max(abs(tr[TR_OMEGA]), abs(tr[TR_FAST_OMEGA]))
    hh = max(h, 1e-12)
    w_f = min(max(BW_FRACTION * n_p * speed, fast_min, bw_min), 0.5 / hh)
    e = budget * speed
    w = e * e / (1.25 * r * hh) if r > 0.0 else w_f
    w = min(max(w, bw_min), w_f)
    lw = math.log(w)
    if math.isnan(log_bw):
        log_bw = lw
    else:
        log_bw += -math.expm1(-math.exp(log_bw) * hh / BW_SMOOTH) * (lw - log_bw)
    return math.exp(log_bw), w_f, log_bw


def hold_tracker(tr, dt, gain, bw_min):
    """The speed law over a sample without a rate: (omega_hat, bandwidth in use,
    new tracker state). The speeds are held; the accelerations fade at the
    bandwidth in use (``gain``, or the automatic law's last, or ``bw_min``)."""
    log_bw = tr[TR_LOG_BW]
    h = min(dt, 1e6)
    bw = gain if gain > 0.0 else (bw_min if math.isnan(log_bw) else math.exp(log_bw))
    d = math.exp(-bw * h)
    # the accelerations TR_ALPHA and TR_FAST_ALPHA faded (slices by literals, as numba needs)
    state = tr[:1] + (tr[TR_ALPHA] * d,) + tr[2:9] + (tr[TR_FAST_ALPHA] * d,) + tr[10:]
    return tr[TR_OMEGA], tr[TR_BANDWIDTH], state


def tracker_step(
    tr, dt, z, var, excited, delay, gain, budget, bw_min, n_p, ntau, rls, forget, fast_min, z_raw
):
    """The speed law of one sample: (omega_hat, bandwidth in use, new tracker state).

    With ``gain`` > 0 one alpha-beta law at that bandwidth (the RLS line, memory
    forgetting_tau or RLS_TIME_CONSTANTS/gain, keeps a fast law at ``gain`` as its guard).
    Without, two: a fast alpha-beta law at w_f = BW_FRACTION |omega_e| and the slow
    law at the noise-budget bandwidth w_s; the slow estimate is kept within TUBE
    standard deviations of the fast one's noise (sigma_f^2 = 1.25 R dt w_f), so
    in steady state the output has the slow law's noise and in a transient it
    follows the fast law as soon as the slow one falls behind by more than the
    fast one's noise could explain. The fast law's lowest bandwidth is
    ``fast_min`` [1/s] (FAST_MIN for the frequency methods, PLL_MIN for flux_pll).
    The rates' noise R is measured on ``z_raw``, the rate before the harmonic comb
    (``z`` itself where there is none): the comb's mean hides the white noise from
    second differences but leaves its density at the law's frequencies as it was,
    and that density is what the noise budget and the tube are about.
    """
    if not excited:
        return hold_tracker(tr, dt, gain, bw_min)
    ws, al, log_bw, big_w, tbar, zbar, stt, stz, wf, af, r_bar, used = tr[:12]
    z1, z2, lacc, lw = tr[12:16]
    h = min(dt, 1e6)
    r_bar, z1, z2, lacc, lw = rate_noise(tr, h, z_raw, var, ntau)
    if gain > 0.0:
        w_s, w_f = gain, gain
        log_bw = math.log(gain)
    else:
        w_s, w_f, log_bw = bandwidths(tr, h, r_bar, budget, bw_min, n_p, fast_min)
    if rls:
        tau = forget if forget > 0.0 else RLS_TIME_CONSTANTS / w_s
        # weights: the measured rate noise (slowly varying), not the per-sample
        # SNR model, which follows the harmonics' phase and would bias the line
        ws, al, big_w, tbar, zbar, stt, stz = rls_line(
            big_w, tbar, zbar, stt, stz, al, h, z, r_bar, delay, tau
        )
        if not math.isfinite(ws):  # degenerate sums: start the fit again
            ws, al, big_w, tbar, zbar, stt, stz = tr[TR_OMEGA], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    else:
        ws, al = alpha_beta(ws, al, h, z, delay, w_s)
    used = w_s
    if gain > 0.0 and not rls:
        wf, af = ws, al
    else:
        # the fast law: the guard of the slow one (and of the RLS line, whose
        # memory of a slope could carry it off), and the channels' centre
        wf, af = alpha_beta(wf, af, h, z, delay, w_f)
        band = TUBE * math.sqrt(1.25 * r_bar * h * w_f)
        if ws < wf - band or ws > wf + band:  # the slow law falls behind
            ws = wf - band if ws < wf - band else wf + band
            # anti-windup: pulled along, the slow law assumes no acceleration
            # (its own update from a state it was pulled off winds up, the fast
            # law's is too noisy: either makes it wander for 1/w_s after the
            # transient); a steady ramp is followed at the tube's edge
            al = 0.0
            if rls:
                # the line is a fit of the rates, not a loop: it stays as it is
                # and forgets at the fast law's pace while it is held in the tube
                k = math.exp(-w_f * h)
                big_w *= k
                stt *= k
                stz *= k
            used = w_f
    state = (ws, al, log_bw, big_w, tbar, zbar, stt, stz, wf, af, r_bar, used)
    return ws, used, state + (z1, z2, lacc, lw)


def rls_line(big_w, tbar, zbar, stt, stz, slope, h, z, var, delay, tau):
    """Exponentially weighted straight-line fit of the rates, one sample.

    Weights w = 1/R, forgetting exp(-dt/tau). The fit is kept as weighted means
    and centred moments (Welford's form, which does not cancel): W = sum w,
    tbar and zbar the weighted means of tau_j = t_j - d_j - t_k (< 0) and z_j,
    where d_j is the ``delay`` of rate j (half a step, plus the comb's delay at
    low speed), Stt = sum w (tau - tbar)^2, Stz = sum w (tau - tbar)(z - zbar).
    A new step shifts tbar by -dt and scales everything old by the forgetting
    factor; the slope is Stz / Stt and the speed now the line at tau = 0. Each
    rate sits at the time it describes: with the comb, whose delay grows as the
    speed falls, a line through rates placed at one common delay is tilted (on
    a held-out 1.5-pu/s ramp through zero 1.18 % of the floor, 0.76 % placed
    each at its own). Returns (omega, slope, W, tbar, zbar, Stt, Stz).
    """
    a = math.exp(-h / tau)
    w = 1.0 / var
    old = a * big_w
    big_w = old + w
    dtau = -delay - (tbar - h)  # the new rate's time (-delay) minus the shifted mean
    dz = z - zbar
    f = w / big_w
    tbar = (tbar - h) + f * dtau
    zbar = zbar + f * dz
    c = w * old / big_w
    stt = a * stt + c * dtau * dtau
    stz = a * stz + c * dtau * dz
    if stt > 0.0:
        slope = stz / stt
    return zbar - slope * tbar, slope, big_w, tbar, zbar, stt, stz


#: The functions of this module that the kernel compiles.
COMPILED = (
    "alpha_beta",
    "rate_noise",
    "bandwidths",
    "hold_tracker",
    "tracker_step",
    "rls_line",
)
