"""The front end of ``frequency`` and ``frequency_rls``: offsets, filter, rates, comb, canceller.

Measurement chain, per signal (current, voltage) x = alpha + j beta:

1. Offset. A sensor offset is a standing vector; every stator quantity of a
   turning motor rotates. The offset estimate m is the running mean of what
   the fundamental leaves,

       m[k] = m[k-1] + (1 - exp(-dt/tau)) (x[k] - m[k-1] - e^{j omega_c dt} y[k-1]),
       tau = min(offset_tau, OFFSET_RADIANS / |omega_c|),

   (y the filtered fundamental of step 2), and x - m goes on: a mean over
   OFFSET_RADIANS electrical radians (about three turns), at most offset_tau.
   The DC a drive's measured current carries is not the sensor's offset
   alone: the current controller regulates part of it out, more under load
   than at idle (the robot-joint motor with a 0.5-A offset: |m| 0.41 A at
   idle, 0.10 A under load), so the mean must relearn within a few turns
   after a load step (at 2100 rad/s electrical a 0.1-s mean leaves 0.80 % in
   the load recovery, 20 radians 0.67 %). The fundamental keeps part of a DC
   error d = delta - m in y (at omega T = FILTER_RADIANS = 2, 1 / (1 - 2j)), so
   d decays as exp(-(0.8 - 0.4j sign omega_c) t / tau). m learns only while
   |omega_c| offset_tau > OFFSET_RADIANS (200 rad/s electrical at the default
   0.1 s), where the two memories meet; below, m is frozen: offsets are
   constants of the sensors, learnt while the signals turn fast enough to
   tell them from the fundamental (learning at low speed couples with the
   speed estimate: offset_tau = 1 s, the same 20 radians down to 20 rad/s
   electrical, left the Table 1 motor with offsets at 15.8 % for 14.9 %, cost
   it 0.45 -> 0.63 % at idle without offsets, and flux_pll lost the IPM's
   3-pu/s zero crossing).
2. Positive-sequence filter. A complex first-order band-pass centred at the
   electrical speed of the fast law below, omega_c = n_p omega_f,

       y[k] = a e^{j omega_c dt} y[k-1] + (1 - a) x[k],   a = exp(-dt/T),

   passes the positive sequence at omega_c with gain 1 and phase 0 and
   attenuates the negative sequence that a gain mismatch makes (at -omega_e:
   by |1 + 2 j omega_e T|), what is left of the offset (at 0: |1 + j omega_e T|)
   and the 6k +- 1 harmonics. For a rotating vector the output rotates at the
   input's rate whatever omega_c is, so the rate stays exact in steady state;
   at omega_c = 0 it is the low-pass (11). T = min(filter_T, FILTER_RADIANS /
   |omega_c|): a few electrical radians of memory, so small fast motors get a
   short filter. Centred on the speed, the filter adds no delay to the rate:
   in the frame turning at omega_c a signal at omega_c is constant, and only a
   difference omega - omega_c passes the low-pass of time constant T. So the
   rate the law sees is omega_c + (omega - omega_c) / (1 + s T): with the law
   C(s) = (2 w s + w^2) / s^2 below, a speed step leaves the error
   E / step = (1 + s T) s^2 / ((1 + s T) s^2 + 2 w s + w^2) (the closed form
   test_excitation.py checks). The phase increment itself is the rate half a
   step ago (d = dt/2, compensated by the speed law).
3. Rate and weight. The rate is the phase increment between successive
   filtered samples, angle(y[k] conj(y[k-1])) / (n_p dt) [rad/s mechanical],
   and its weight the SNR s = |y|^2 / (N (1 - a) / (1 + a)), N the noise
   power of x from its second differences taken along the rotation
   (:func:`noise_step`); a sample within min_snr of that filtered noise has no
   weight. Whether x still carries the signal y predicts (p = e^{j omega_c dt}
   y[k-1]) or has vanished into noise is a sequential test (Page's CUSUM): the
   log-likelihood ratio of "signal" over "noise alone" for complex Gaussian
   noise of power N, (|x|^2 - |x - p|^2) / N, is summed into an evidence E held
   within [0, 2 thr] (thr = min_snr^2), and a sample carries a rate only while
   E >= thr. A signal with a per-sample SNR rho = |p|^2 / N turns on or off
   within thr / rho samples: at once for a strong one, over a few milliseconds
   for one below its per-sample noise (the voltage of a traction motor idling
   at 0.1 pu under dead time, whose reference carries 6-V steps at every zero
   crossing of a noisy zero current: a per-sample test |x|^2 > thr N passed
   4 % of its samples, this one all), and never for pure noise, whose ratio has
   a negative mean (-|p|^2 / N). The tangential
   noise of the new sample, (1 - a) n / |y|, gives the rate a variance of
   (1 - a^2) / (2 s (n_p dt)^2); rates fused by weights s have

       R = (1 - a^2) / (2 (n_p dt)^2 (s_i + s_v))     [(rad/s)^2].

4. Harmonic comb at low speed. Dead time and the back-EMF's shape put the
   6k +- 1 harmonics on the currents and voltages; in the rate they sit at
   6k omega_e. Above the fast law's floor (below) they are 4 / BW_FRACTION = 24
   bandwidths away, but as the speed falls towards zero they sweep down into
   the law's band (at 10 rad/s electrical the 6th harmonic is at 60 rad/s,
   three floor bandwidths), and the current controller's ripple there passes
   as a speed error. The fused rate is therefore averaged over one period of
   the 6th harmonic, L = 2 pi / (COMB_HARMONIC omega_b) (at most COMB_MAX =
   1 / FAST_MIN, whose delay is half the floor law's time constant, and what
   the history of COMB_SAMPLES rates holds),

       z_L[k] = (1/n) sum_{j<n} z[k-j],   n = round(L / dt),

   a comb whose zeros sit on every 6k omega_e. Its delay is exact and known,
   (n - 1) dt / 2 (the mean of a straight line is its middle), and goes into
   the speed law's delay term, so a ramp still leaves no lag. The average
   is blended in by beta = clip(2 - BW_FRACTION omega_b / FAST_MIN, 0, 1):
   fully where the fast law sits at its floor, not at all above twice that
   speed, where its delay would only cost phase in fast transients (and not
   with an explicit ``estimator.gain``, which fixes the law as it is). Kept as
   prefix sums in a ring (one subtraction a sample, rebased before they lose
   precision); a sample without a rate empties it. The speed that sets L and
   beta is omega_b = max(|omega_c|, n_p (|z| - TUBE sqrt(R_m))), R_m the rates'
   measured noise: in a fast start from standstill the rates show the speed
   before the law does, and a comb set by the lagging law (full, 50 ms long)
   would add its delay to that lag; but only the part of |z| that stands out of
   its noise counts, or the noise of each rate would set the length of its own
   mean (a high rate shortens the mean it dominates): with omega_b =
   max(|omega_c|, n_p |z|) a voltage at a per-sample SNR of 1 at 30 rad/s gave
   +18 % (+2.4 % at an SNR of 10; now -0.3 % and -0.05 %), the traction motor
   idling at 0.1 pu under dead time +1.4 % off its rates' mean. For the
   same reason the comb fades in, beta scaled by min(1, t_s FAST_MIN /
   COMB_SETTLE), over the first 0.2 s (t_s) of rates after the signals appear:
   while the law converges from omega0 (the IPM's start-up: whole-run RMS
   error 3.7 rad/s with omega_c alone, 3.1 with omega_b, 2.7 with the
   fade-in as well, 2.6 without a comb).

5. Ripple at the electrical frequency, at low speed. A sensor offset is a
   DC current that the current controller turns into a real one: the torque
   ripples at omega_e and so does a light rotor (the Table 1 motor at idle,
   60 rad/s electrical, 0.1 / 0.15-A offsets: +-11 % of its speed), and the
   rates with it. At the fast law's floor omega_e is within three of its
   bandwidths, so the law followed the ripple (4.6 % off the rotor's period
   mean; the comb's 6th-harmonic mean passes it). A canceller takes the
   component at omega_e out of the rate: the phasor c of the ripple, adapted on
   the fast law's residual (the rate minus what the law predicts for it, so
   that the speed itself, constant or a ramp, leaves c at zero),

       r[k] = z_L[k] - Re(c e^{j theta}) - (omega_f + alpha_f (dt - delay)),
       c += gamma min(1, W |omega_c| dt) r[k] e^{-j theta},   theta += omega_c dt,

   and the rate goes on as z_L - gamma Re(c e^{j theta}). From rate to residual
   this is the notch (s^2 + omega_c^2) / (s^2 + W |omega_c| s + omega_c^2) of
   width W = RIPPLE_WIDTH (a third of omega_e), with no gain at DC and no delay.
   The blend gamma rises from 0 at 40 rad/s electrical to 1 at 60, stays 1 to
   160 and falls to 0 at 240 (RIPPLE_BAND, in units of FAST_MIN). Below two fast
   bandwidths the drive's own transients (a ramp's onset, a load step) have their
   energy at omega_e, and a notch there learns them and rings them out afterwards
   (the Table 1 motor's ramp from 30 rad/s electrical: 0.46 -> 1.04 % with the notch
   from 20 rad/s, 1.15 % from 30); above 240 the swing of a rotor is small (the
   Table 1 motor with offsets at 270 rad/s electrical: 0.06 % under load without the
   notch), and a wider band costs the ramps from 0.1 pu (0.13 % with the band up to
   8 FAST_MIN, 0.17 % to 12, 0.30 % to 16) and the IPM with offsets at idle. Where gamma is 0
   c is zero (forgotten in a sweep through zero); it stays zero over the first
   RIPPLE_SETTLE / FAST_MIN = 0.3 s of rates (the law's convergence from omega0 is
   no ripple: started after 0.2 s, with the comb, it learnt that convergence's tail
   and motor_identify's transient fit on a start-up moved lambda_m by 4.2 %), and
   with an explicit gain.
   The width trades the ripple's removal against how long a transient rings:
   a quarter of omega_e left 0.06 % after the load step of the Table 1 PWM case
   (frequency_rls, 0.03 % with a third), a half 0.63 % on that ramp (0.43 %).
   Its amplitude is reported (``rate_ripple`` [rad/s]: |c| times |1 + j omega_e T|,
   the ripple of the signals' rotation rate before the channels' filter).
"""

from __future__ import annotations

import math

from .constants import (
    BW_FRACTION,
    COMB_HARMONIC,
    COMB_MAX,
    COMB_SETTLE,
    EXP_GAMMA,
    FAST_MIN,
    FILTER_RADIANS,
    NOISE_UP,
    OFFSET_RADIANS,
    RIPPLE_BAND,
    RIPPLE_SETTLE,
    RIPPLE_WIDTH,
    TUBE,
    WARM_UP,
)
from .speed_law import TR_FAST_ALPHA, TR_FAST_OMEGA, TR_RATE_NOISE, tracker_step

#: A noise floor's state (:func:`noise_step`): the two samples before (re, im), how
#: many are stored, the log-mean's accumulator (re, im), the count.
NOISE = 8
#: A channel's state, its slots in order: offset m [A or V], filtered fundamental y, have,
#: the presence test's evidence E (step 3).
CH_OFFSET_RE, CH_OFFSET_IM, CH_Y_RE, CH_Y_IM, CH_HAVE, CH_EVIDENCE = range(6)
CHANNEL = CH_EVIDENCE + 1

#: The comb's and canceller's state, its slots in order: where the newest prefix sum sits
#: in the history, how many rates it holds; the canceller's angle [rad] and phasor c.
CB_NEWEST, CB_HELD, CB_ANGLE, CB_RIPPLE_RE, CB_RIPPLE_IM = range(5)
COMB = CB_RIPPLE_IM + 1


def noise_step(ns, dt, xr, xi, tau, floor2, rot=0.0, up=1.0):
    """NoiseFloor.step on a state tuple: (estimate, new state).

    State (x1 re, im, x2 re, im, stored, acc re, im, count); see
    :class:`~sensorless_speed.excitation.NoiseFloor` for the estimate. With
    ``rot`` = omega_c dt [rad] the second difference is taken along a vector
    rotating by ``rot`` a step, x[k] - 2 r x[k-1] + r^2 x[k-2] with
    r = e^{j rot}: zero for a signal turning at omega_c, so that the curvature
    of a clean fast-turning signal does not count as noise (rot = 0: the plain
    second difference). With ``up`` > 1 a value above the running mean weighs
    ``up`` times more: the estimate rises within a few samples when a clean
    signal vanishes into its noise, and falls at the pace of ``tau``.
    """
    x1r, x1i, x2r, x2i, stored, accr, acci, count = ns
    est = math.inf
    if stored >= 2.0:
        if rot == 0.0:
            d2r = xr - 2.0 * x1r + x2r
            d2i = xi - 2.0 * x1i + x2i
        else:
            c, s = math.cos(rot), math.sin(rot)
            c2, s2 = c * c - s * s, 2.0 * c * s
            d2r = xr - 2.0 * (c * x1r - s * x1i) + (c2 * x2r - s2 * x2i)
            d2i = xi - 2.0 * (s * x1r + c * x1i) + (s2 * x2r + c2 * x2i)
        e = max((d2r * d2r + d2i * d2i) * (1.0 / 6.0), floor2)
        w = 1.0 - math.exp(-max(dt, 0.0) / tau)
        log_e = math.log(e) if e > 0.0 else -math.inf
        if up != 1.0 and acci > 0.0 and log_e * acci > accr:
            w = min(1.0, up * w)
        accr = (1.0 - w) * accr + w * log_e
        acci = (1.0 - w) * acci + w
        count += 1.0
        if count >= WARM_UP:
            if acci != 0.0:
                r = accr / acci
            elif accr == 0.0:
                r = math.nan
            else:
                r = math.copysign(math.inf, accr)
            est = math.inf if r > 709.0 else math.exp(r) * EXP_GAMMA
            if not est >= floor2 and not math.isnan(est):
                est = floor2
        count = min(count, float(WARM_UP))
    else:
        stored += 1.0
    return est, (xr, xi, x1r, x1i, stored, accr, acci, count)


def fresh_noise() -> tuple:
    """Noise-floor state before any sample."""
    return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def fresh_channel() -> tuple:
    """Channel state before any sample."""
    return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def fresh_comb() -> tuple:
    """Comb state (newest slot, rates held) before any rate; its history is
    ``numpy.zeros(COMB_SAMPLES)``."""
    return (0.0, 0.0, 0.0, 0.0, 0.0)


def offset_gain(h, w, off_tau):
    """Gain of the offset means for a step of h [s] at w [rad/s electrical]:
    1 - exp(-h / tau), tau = min(off_tau, OFFSET_RADIANS / |w|) (module docstring,
    step 1; the frequency methods' channels and flux_pll's flux DC)."""
    return -math.expm1(-h * max(1.0 / off_tau, abs(w) / OFFSET_RADIANS))


def filter_memory(filter_t, w_c):
    """The positive-sequence filter's time constant T [s] at w_c [rad/s electrical]:
    ``filter_t``, at most FILTER_RADIANS electrical radians (module docstring, step 2)."""
    if abs(w_c) * filter_t > FILTER_RADIANS:
        return FILTER_RADIANS / abs(w_c)
    return filter_t


def channel_step(ch, ns, dt, safe_dt, zr, zi, w_c, filter_t, off_tau, n_p, thr, ntau, floor2):
    """One sample of one signal: (rate, SNR, a, channel state, noise state)."""
    mr, mi, yr, yi, have, evidence = ch
    h = min(dt, 1e6)
    if have != 0.0 and abs(w_c) * off_tau > OFFSET_RADIANS:
        # the mean of what the fundamental (y, turned by one step) leaves
        g = offset_gain(h, w_c, off_tau)
        c, s = math.cos(w_c * h), math.sin(w_c * h)
        mr += g * (zr - mr - (c * yr - s * yi))
        mi += g * (zi - mi - (s * yr + c * yi))
    xr = zr - mr
    xi = zi - mi
    noise, ns = noise_step(ns, dt, zr, zi, ntau, floor2, w_c * h, NOISE_UP)
    if have == 0.0:
        return 0.0, 0.0, 0.0, (mr, mi, xr, xi, 1.0, 0.0), ns
    a = math.exp(-h / filter_memory(filter_t, w_c))
    c = a * math.cos(w_c * h)
    s = a * math.sin(w_c * h)
    nr = c * yr - s * yi + (1.0 - a) * xr
    ni = s * yr + c * yi + (1.0 - a) * xi
    wr = nr * yr + ni * yi  # y[k] conj(y[k-1])
    wi = ni * yr - nr * yi
    rate = math.atan2(wi, wr) / (n_p * safe_dt)
    snr = 0.0
    # The presence test (module docstring, step 3): the evidence that x is the signal y
    # predicts rather than noise alone, accumulated within [0, 2 thr].
    cr, si = math.cos(w_c * h), math.sin(w_c * h)
    er = xr - (cr * yr - si * yi)  # x minus the prediction e^{j w_c h} y[k-1]
    ei = xi - (si * yr + cr * yi)
    x2 = xr * xr + xi * xi
    e2 = er * er + ei * ei
    if noise > 0.0:
        llr = (x2 - e2) / noise
    else:
        llr = math.inf if e2 < x2 else (-math.inf if e2 > x2 else 0.0)
    evidence = min(max(evidence + llr, 0.0), 2.0 * thr)
    if evidence >= thr and noise < math.inf:
        den = noise * ((1.0 - a) / (1.0 + a))
        mag = math.hypot(wr, wi)
        if den != 0.0:
            snr = mag / den
        else:
            snr = math.nan if mag == 0.0 else math.inf
    return rate, snr, a, (mr, mi, nr, ni, 1.0, evidence), ns


def fuse(rate_i, w_i, rate_v, w_v, a, n_p, safe_dt, thr):
    """SNR-weighted rate [rad/s], its variance R [(rad/s)^2] (inf: nothing excited)."""
    w_i = w_i if w_i > thr else 0.0
    w_v = w_v if w_v > thr else 0.0
    total = w_i + w_v
    if not total > 0.0:
        return 0.0, math.inf, False
    z = (w_i * rate_i + w_v * rate_v) / total
    q = n_p * safe_dt
    return z, (1.0 - a * a) / (2.0 * q * q * total), True


def comb_span(w, dt, count, n_hist):
    """The comb's length in rates at the electrical speed w [rad/s]: one period of the
    COMB_HARMONIC-th harmonic, at most COMB_MAX, the rates held and the history."""
    span = COMB_MAX
    if abs(w) * COMB_MAX * COMB_HARMONIC > 2.0 * math.pi:
        span = 2.0 * math.pi / (COMB_HARMONIC * abs(w))
    return min(math.floor(span / dt + 0.5), count, n_hist - 1.0)


def comb_step(hist, cb, z, dt, w_c, n_p, r, excited, auto):
    """One rate through the low-speed harmonic comb (module docstring, step 4):
    (rate, its extra delay [s], new comb state). ``hist`` (COMB_SAMPLES prefix
    sums) is updated in place; its length and blend follow the speed omega_b =
    max(|w_c|, n_p (|z| - TUBE sqrt(r))) [rad/s electrical]: the fast law's, or the
    rate's where it stands out of its noise r [(rad/s)^2] (module docstring, step 4).
    Not ``auto`` (an explicit gain): the rate as it is."""
    head, count = cb[CB_NEWEST], cb[CB_HELD]
    rest = cb[2:]
    if not excited:
        return z, 0.0, (head, 0.0) + rest
    n_hist = hist.shape[0]
    k = int(head)
    # the rates lead the law in a fast start; the rate's own noise must not set the
    # length of its own mean (a bias: +18 % at a per-sample SNR of 1), so only what
    # stands out of that noise by TUBE of its standard deviations counts
    w_b = max(abs(w_c), n_p * (abs(z) - TUBE * math.sqrt(r)))
    s_new = hist[k] + z
    k = (k + 1) % n_hist
    hist[k] = s_new
    count += 1.0  # rates since the signals appeared
    if abs(s_new) > 1e8:  # rebase: the differences stay, the sums stay small
        for j in range(n_hist):
            hist[j] -= s_new
    beta = min(max(2.0 - BW_FRACTION * w_b / FAST_MIN, 0.0), 1.0)
    beta *= min(count * dt * FAST_MIN / COMB_SETTLE, 1.0)  # count dt: the time t_s
    if beta == 0.0 or not dt > 0.0 or not auto:
        return z, 0.0, (float(k), count) + rest
    n = comb_span(w_b, dt, count, n_hist)
    if n < 2.0:
        return z, 0.0, (float(k), count) + rest
    mean = (hist[k] - hist[(k - int(n)) % n_hist]) / n
    return z + beta * (mean - z), beta * (n - 1.0) * dt / 2.0, (float(k), count) + rest


def ripple_step(cb, z, h, w_c, pred, excited, auto):
    """The rate ``z`` [rad/s] through the canceller of its ripple at the electrical
    frequency ``w_c`` [rad/s electrical] (module docstring, step 5): (rate, new comb
    state). ``pred`` is the fast law's prediction of this rate; ``h`` the step [s].
    Not ``excited``: the angle turns on, the rate is z. Not ``auto`` (an explicit
    gain): z as it is."""
    head, count, th, cr, ci = cb
    th_next = (th + w_c * h) % (2.0 * math.pi)
    if not excited or not auto:
        return z, (head, count, th_next, cr, ci)
    if count * h * FAST_MIN < RIPPLE_SETTLE:  # the law still converges: no ripple yet
        return z, (head, count, th_next, 0.0, 0.0)
    w = abs(w_c) / FAST_MIN
    lo, on, off, hi = RIPPLE_BAND
    gamma = min(max((w - lo) / (on - lo), 0.0), 1.0) * min(max((hi - w) / (hi - off), 0.0), 1.0)
    if gamma == 0.0:  # off: forgotten (a sweep through zero, a fast motor)
        return z, (head, count, th_next, 0.0, 0.0)
    c, s = math.cos(th), math.sin(th)
    ref = cr * c - ci * s  # Re(c e^{j theta})
    g = gamma * min(RIPPLE_WIDTH * abs(w_c) * h, 1.0) * (z - ref - pred)
    cr += g * c
    ci -= g * s
    return z - gamma * ref, (head, count, th_next, cr, ci)


def frequency_step(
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
    rls,
    forget,
):
    """One sample of ``frequency`` (rls False) or ``frequency_rls``.

    Returns (omega_hat, excited, rate z, variance R, bandwidth, channel i, channel v,
    noise i, noise v, tracker, comb) with the new states (``hist``, the comb's
    history, in place).
    """
    safe_dt = dt if dt > 0 else 1.0
    w_c = n_p * tr[TR_FAST_OMEGA]  # the fast (alpha-beta) estimate
    r_i, s_i, a_i, ch_i, n_i = channel_step(
        ch_i, n_i, dt, safe_dt, i1, i2, w_c, p_filter_t, p_off_tau, n_p, thr, ntau, floor_i2
    )
    r_v, s_v, a_v, ch_v, n_v = channel_step(
        ch_v, n_v, dt, safe_dt, v1, v2, w_c, p_filter_t, p_off_tau, n_p, thr, ntau, floor_v2
    )
    a = max(a_i, a_v)
    z, var, excited = fuse(r_i, s_i, r_v, s_v, a, n_p, safe_dt, thr)
    h = min(dt, 1e6)
    zc, lag, cb = comb_step(hist, cb, z, h, w_c, n_p, tr[TR_RATE_NOISE], excited, gain <= 0.0)
    # the phase increment over [t - dt, t] is the rate at t - dt/2
    delay = 0.5 * h + lag
    # the fast law's prediction of this rate (its residual is what the canceller sees)
    zc, cb = ripple_step(
        cb, zc, h, w_c, tr[TR_FAST_OMEGA] + tr[TR_FAST_ALPHA] * (h - delay), excited, gain <= 0.0
    )
    w, bw, tr = tracker_step(
        tr, dt, zc, var, excited, delay, gain, budget, bw_min, n_p, ntau, rls, forget, FAST_MIN, z
    )
    return w, excited, z, var, bw, ch_i, ch_v, n_i, n_v, tr, cb


#: The functions of this module that the kernel compiles.
COMPILED = (
    "noise_step",
    "offset_gain",
    "filter_memory",
    "channel_step",
    "fuse",
    "comb_span",
    "comb_step",
    "ripple_step",
    "frequency_step",
)
