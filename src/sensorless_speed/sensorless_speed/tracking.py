"""The tracking front end and speed laws of ``frequency`` and ``frequency_rls``, once.

Every function here is the per-sample step in plain floats and tuples, written
so that numba compiles it unchanged (:mod:`sensorless_speed.kernels` does, for
the compiled kernel) and Python runs it as it is (the estimators' float path,
without numba). There is no second (numpy) copy: changing a law is one edit.

Measurement chain, per signal (current, voltage) x = alpha + j beta:

1. Offset. A sensor offset is a standing vector; every stator quantity of a
   turning motor rotates. The offset estimate m is the running mean of what
   the fundamental leaves,

       m[k] = m[k-1] + (1 - exp(-dt/tau)) (x[k] - m[k-1] - e^{j omega_c dt} y[k-1]),
       tau = min(offset_tau, OFFSET_TURNS / |omega_c|),

   (y the filtered fundamental of step 2), and x - m goes on: a mean over
   OFFSET_TURNS electrical radians (about three turns), at most offset_tau.
   The DC a drive's measured current carries is not the sensor's offset
   alone: the current controller regulates part of it out, more under load
   than at idle (the robot-joint motor with a 0.5-A offset: |m| 0.41 A at
   idle, 0.10 A under load), so the mean must relearn within a few turns
   after a load step (at 2100 rad/s electrical a 0.1-s mean leaves 0.80 % in
   the load recovery, 20 radians 0.67 %). The fundamental keeps part of a DC
   error d = delta - m in y (at omega T = FILTER_TURNS = 2, 1 / (1 - 2j)), so
   d decays as exp(-(0.8 - 0.4j sign omega_c) t / tau). m learns only while
   |omega_c| offset_tau > OFFSET_TURNS (200 rad/s electrical at the default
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
   at omega_c = 0 it is the low-pass (11). T = min(filter_T, FILTER_TURNS /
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
   (:func:`noise_step`); a sample within min_snr of N, or below half |y| (a
   signal that has just dropped or vanished), has no weight. The tangential
   noise of the new sample, (1 - a) n / |y|, gives the rate a variance of
   (1 - a^2) / (2 s (n_p dt)^2); rates fused by weights s have

       R = (1 - a^2) / (2 (n_p dt)^2 (s_i + s_v))     [(rad/s)^2].

4. Harmonic comb at low speed. Dead time and the back-EMF's shape put the
   6k +- 1 harmonics on the currents and voltages; in the rate they sit at
   6k omega_e. Above the fast law's floor (below) they are 4 / BW_TURNS = 24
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
   is blended in by beta = clip(2 - BW_TURNS omega_b / FAST_MIN, 0, 1):
   fully where the fast law sits at its floor, not at all above twice that
   speed, where its delay would only cost phase in fast transients (and not
   with an explicit ``estimator.gain``, which fixes the law as it is). Kept as
   prefix sums in a ring (one subtraction a sample, rebased before they lose
   precision); a sample without a rate empties it. The speed that sets L and
   beta is omega_b = max(|omega_c|, n_p |z|): in a fast start from standstill
   the rates show the speed before the law does, and a comb set by the
   lagging law (full, 50 ms long) would add its delay to that lag. For the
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

- the fast law at w_f = BW_TURNS |omega_e| (at least FAST_MIN, ``min_bandwidth``): fast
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
forgetting_tau (auto: RLS_TURNS / w_s), kept as weighted means and centred
moments (:func:`rls_line`).
"""

from __future__ import annotations

import math

#: The offset estimates average over this many electrical radians (at most
#: offset_tau), and learn while omega_e offset_tau exceeds it [rad].
OFFSET_TURNS = 20.0
#: The channels' noise estimates rise this much faster than they fall [-].
NOISE_UP = 10.0
#: A sample below sqrt(DROP2) |y| (the signal dropped) carries no rate.
DROP2 = 0.25
#: flux_pll's integrator bias follows the observer's corrections over this many
#: electrical radians [rad].
BIAS_TURNS = 10.0
#: flux_pll's dead-time compensation fades in as |i|^2 / (the current's noise power)
#: rises from the first to the second [-] (|i| from 0.5 to 1.5 noise RMS): a current
#: within its noise has no direction its phases' signs could follow.
DEAD_TIME_FADE = (0.25, 2.25)
#: flux_pll's radial correction spans at least this many electrical radians [rad]: its
#: rate at most |omega_e| / OBSERVER_TURNS (and at most ``observer_rate``).
OBSERVER_TURNS = 1.0 / 3.0
#: A rate or instantaneous speed beyond this [rad/s] carries no information
#: (degenerate: every estimator and the kernel reject it).
MAX_SPEED = 1e9
#: Filter memory at most this many electrical radians [rad].
FILTER_TURNS = 2.0
#: Bandwidth at most this fraction of |omega_e| [-].
BW_TURNS = 0.25
#: Lowest bandwidth of the fast law [1/s] (start-up and low speed).
FAST_MIN = 20.0
#: The rates are averaged over one period of this harmonic of omega_e [-] at low speed.
COMB_HARMONIC = 6.0
#: The average spans at most this long [s] (near zero speed): its delay, half of it,
#: stays within half the time constant of the fast law at its floor (FAST_MIN below).
COMB_MAX = 0.05
#: The average's history holds this many rates (at most COMB_MAX at 20 kHz).
COMB_SAMPLES = 1024
#: After the signals appear the comb fades in over this many time constants of the
#: fast law at its floor (1 / FAST_MIN) [-]: while the law converges from omega0.
COMB_SETTLE = 4.0
#: Width of the canceller's notch at omega_e, a fraction of |omega_e| [-].
RIPPLE_WIDTH = 1.0 / 3.0
#: The canceller's band in units of FAST_MIN [rad/s electrical]: on from the first to
#: the second, fully to the third, off at the fourth (40, 60, 160, 240 rad/s).
RIPPLE_BAND = (2.0, 3.0, 8.0, 12.0)
#: The canceller starts this many time constants of the fast law at its floor after the
#: signals appear (0.3 s), when the law has converged from omega0 [-].
RIPPLE_SETTLE = 6.0
#: Lowest automatic PLL natural frequency of flux_pll [rad/s].
PLL_MIN = 50.0
#: flux_pll's PLL lags a constant electrical acceleration a by a / (3 w_n^2) in angle;
#: the automatic w_n >= sqrt(|a| / PLL_ANGLE) keeps that lag within PLL_ANGLE / 3 [rad].
PLL_ANGLE = 0.01
#: Smoothing of the bandwidth over this many of its time constants [-].
BW_SMOOTH = 5.0
#: RLS memory in units of 1/w_b [-] (the same noise as the tracker).
RLS_TURNS = 2.0
#: The slow law stays within this many standard deviations of the fast one's noise.
TUBE = 3.0
#: The functions the kernel compiles (in this module, where they call each other).
COMPILED = (
    "noise_step",
    "offset_gain",
    "filter_memory",
    "channel_step",
    "fuse",
    "pll_bandwidth",
    "pll_step",
    "restart_flux",
    "hold_tracker",
    "dead_time_sign",
    "flux_step",
    "alpha_beta",
    "rate_noise",
    "bandwidths",
    "rls_line",
    "tracker_step",
    "comb_step",
    "ripple_step",
    "frequency_step",
    "flux_pll_step",
)
#: Channel state: offset (re, im), filtered (re, im), have.
CHANNEL = 5
#: Mean / geometric mean of a chi-square variable of one degree: e^(ln 2 + gamma).
EXP_LOG_CHI2 = 3.5622757
#: Comb state: where the newest prefix sum sits in the history, how many rates it holds;
#: the ripple canceller's angle and phasor (re, im).
COMB = 5
#: Tracker state: omega, alpha, log w_s (NaN: none yet), RLS sums W, tbar, zbar, Stt,
#: Stz, fast omega, fast alpha, measured R, bandwidth in use, the last two rates,
#: log-mean of their second difference and its weight (-1, -0.5: no, one rate yet).
TRACKER = 16


#: e^gamma: mean / geometric mean of an exponentially distributed variable.
EXP_GAMMA = 1.7810724179901979
#: Second differences averaged before a noise estimate counts (:mod:`.excitation`).
WARM_UP = 32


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
    return (0.0, 0.0, 0.0, 0.0, 0.0)


def fresh_comb() -> tuple:
    """Comb state (newest slot, rates held) before any rate; its history is
    ``numpy.zeros(COMB_SAMPLES)``."""
    return (0.0, 0.0, 0.0, 0.0, 0.0)


def fresh_tracker(omega0: float) -> tuple:
    """Tracker state starting from omega0 [rad/s]."""
    rls_sums = (0.0, 0.0, 0.0, 0.0, 0.0)
    return (omega0, 0.0, math.nan, *rls_sums, omega0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0)


def offset_gain(h, w, off_tau):
    """Gain of the offset means for a step of h [s] at w [rad/s electrical]:
    1 - exp(-h / tau), tau = min(off_tau, OFFSET_TURNS / |w|) (module docstring,
    step 1; the frequency methods' channels and flux_pll's flux DC)."""
    return -math.expm1(-h * max(1.0 / off_tau, abs(w) / OFFSET_TURNS))


def filter_memory(filter_t, w_c):
    """The positive-sequence filter's time constant T [s] at w_c [rad/s electrical]:
    ``filter_t``, at most FILTER_TURNS electrical radians (module docstring, step 2)."""
    if abs(w_c) * filter_t > FILTER_TURNS:
        return FILTER_TURNS / abs(w_c)
    return filter_t


def channel_step(ch, ns, dt, safe_dt, zr, zi, w_c, filter_t, off_tau, n_p, thr, ntau, floor2):
    """One sample of one signal: (rate, SNR, a, channel state, noise state)."""
    mr, mi, yr, yi, have = ch
    h = min(dt, 1e6)
    if have != 0.0 and abs(w_c) * off_tau > OFFSET_TURNS:
        # the mean of what the fundamental (y, turned by one step) leaves
        g = offset_gain(h, w_c, off_tau)
        c, s = math.cos(w_c * h), math.sin(w_c * h)
        mr += g * (zr - mr - (c * yr - s * yi))
        mi += g * (zi - mi - (s * yr + c * yi))
    xr = zr - mr
    xi = zi - mi
    noise, ns = noise_step(ns, dt, zr, zi, ntau, floor2, w_c * h, NOISE_UP)
    if have == 0.0:
        return 0.0, 0.0, 0.0, (mr, mi, xr, xi, 1.0), ns
    a = math.exp(-h / filter_memory(filter_t, w_c))
    c = a * math.cos(w_c * h)
    s = a * math.sin(w_c * h)
    nr = c * yr - s * yi + (1.0 - a) * xr
    ni = s * yr + c * yi + (1.0 - a) * xi
    wr = nr * yr + ni * yi  # y[k] conj(y[k-1])
    wi = ni * yr - nr * yi
    rate = math.atan2(wi, wr) / (n_p * safe_dt)
    snr = 0.0
    # The sample must stand out of its noise and of the filtered vector's decay: a
    # signal that has just vanished leaves y turning on for several T while the
    # noise estimate has not caught up yet.
    x2 = xr * xr + xi * xi
    if x2 > thr * noise and x2 > DROP2 * (yr * yr + yi * yi):
        den = noise * ((1.0 - a) / (1.0 + a))
        mag = math.hypot(wr, wi)
        if den != 0.0:
            snr = mag / den
        else:
            snr = math.nan if mag == 0.0 else math.inf
    return rate, snr, a, (mr, mi, nr, ni, 1.0), ns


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


def pll_bandwidth(wn, w_pll, acc_e):
    """Natural frequency of flux_pll's PLL [rad/s]: ``pll_bandwidth``, or for 0 the
    electrical-speed rule of the frequency methods, BW_TURNS |omega_e| (at least
    PLL_MIN), so the PLL keeps lock through the fast transients of small motors,
    and at least sqrt(|acc_e| / PLL_ANGLE) for the speed law's acceleration acc_e
    [rad/s^2 electrical].

    Why the acceleration: the loop (:func:`pll_step`: w' = w_n^2 e + w_n (rate of
    eta - w), theta' = w + 2 w_n e) lags a constant acceleration a in steady state
    by e = a / (3 w_n^2) (theta' = omega gives w = omega - 2 w_n e, w' = a gives
    3 w_n^2 e = a), and settles at w_n after the acceleration changes. At low
    speed the speed rule leaves w_n at PLL_MIN, and a ramp through zero (the IPM's
    3 pu/s: a = 940 rad/s^2 electrical, 0.13 rad of lag at 50 rad/s) rang through
    the crossing (1.9 % of the 0.1-pu floor without dead time); with w_n = 307 rad/s
    there (lag PLL_ANGLE / 3), 0.5 %. In steady state a = 0 and the rule is the
    speed's.
    """
    if wn > 0.0:
        return wn
    w = max(PLL_MIN, BW_TURNS * abs(w_pll))
    a = abs(acc_e) / PLL_ANGLE
    if a > w * w:  # a comparison, so that a NaN acceleration leaves the speed's rule
        w = math.sqrt(a)
    return w


def pll_step(th, wp, er, ei, r, e0r, e0i, dt, wn):
    """flux_pll's PLL on the flux vector eta = er + j ei (|eta| = r), one sample.

    Type 2 (PI): e = sin(angle(eta) - theta), w += w_n^2 e dt, theta += (w + 2 w_n e) dt;
    its frequency w + 2 w_n e is the output (the integrator alone lags a ramp of
    acceleration a by 2 a / w_n). Frequency-assisted: the integrator is also pulled
    towards the flux's own rotation rate angle(eta conj(eta_prev)) / dt with
    bandwidth w_n, so the loop acquires lock from any start (a PLL alone pulls in
    only within a few w_n; ``wn`` is w_n, :func:`pll_bandwidth`). Returns (rate
    [rad/s electrical], theta, w).
    """
    err = (ei * math.cos(th) - er * math.sin(th)) / r
    cr = er * e0r + ei * e0i
    ci = ei * e0r - er * e0i
    if cr != 0.0 or ci != 0.0:
        wp += -math.expm1(-wn * dt) * (math.atan2(ci, cr) / dt - wp)
    w = wp + wn * wn * err * dt
    rate = w + 2.0 * wn * err
    th = (th + rate * dt) % (2.0 * math.pi)
    return rate, th, w


#: flux_pll observer state: flux x (re, im, have), the previous sample's i (re, im) and
#: v (re, im, have), PLL angle and frequency, eta's positive sequence y (re, im) [Wb]
#: and the integrator's input bias b (re, im) [V], then the current's noise state
#: (:func:`noise_step`, for the dead-time voltage's signs).
FLUX = 22


def fresh_flux(w_pll: float) -> tuple:
    """flux_pll observer state before any sample, the PLL at w_pll [rad/s electrical]."""
    return (0.0,) * 9 + (w_pll,) + (0.0,) * 4 + fresh_noise()


def restart_flux(fx):
    """flux_pll's state after a degenerate flux: the observer starts again from the
    next sample (flux and previous sample marked absent, the DC filter and the bias
    forgotten); the PLL and the current's noise estimate go on."""
    return fx[:2] + (0.0,) + fx[3:7] + (0.0,) + fx[8:10] + (0.0, 0.0, 0.0, 0.0) + fx[14:]


def dead_time_sign(i1, i2, noise):
    """Clarke transform (amplitude-invariant) of the phase currents' expected signs.

    erf(i_k / (sqrt 2 sigma)) per phase, sigma^2 = noise / 2 the per-phase variance
    of the current's noise (``noise`` its complex power, :func:`noise_step`): a
    phase current within its noise has an unknown sign and weighs little. The
    whole vector fades in as |i|^2 / noise rises through DEAD_TIME_FADE (|i| from
    0.5 to 1.5 noise RMS: a current within its noise has no direction, and at idle
    the phases' signs are the noise's): given u_dt, the IPM at idle 0.05 % for
    0.13 % without the fade, the robot-joint motor 0.10 % for 0.17 %, the 3-pu/s
    crossing (0.43 %) and the Table 1 reversal (7.0 %) unchanged; a wider fade cost
    the reversal, whose light load leaves the crossing's current near its noise
    (1 to 3 noise RMS: 27 %), or the held-out robot offsets case at idle (2 to 4:
    1.0 % for 0.77 %). Before the noise is
    known (inf): zero. |s| is 4/3 (or 2/sqrt 3) for currents well above it.
    """
    if not noise < math.inf or noise <= 0.0:
        return 0.0, 0.0
    lo, hi = DEAD_TIME_FADE
    w = min(max(((i1 * i1 + i2 * i2) / noise - lo) / (hi - lo), 0.0), 1.0)
    if w == 0.0:
        return 0.0, 0.0
    k = 1.0 / math.sqrt(noise)  # 1 / (sqrt 2 sigma)
    half_b = 0.8660254037844386 * i2
    sa = math.erf(k * i1)
    sb = math.erf(k * (-0.5 * i1 + half_b))
    sc = math.erf(k * (-0.5 * i1 - half_b))
    return w * (2.0 * sa - sb - sc) / 3.0, w * (sb - sc) * 0.5773502691896258


def flux_step(
    fx, dt, i1, i2, v1, v2, ind, res, lam, ld_lq, rate_obs, wn, n_p, off_tau, ntau, fl_i2, u_dt
):
    """One sample of flux_pll's observer, DC rejection and PLL: (psi, phi, ok, state).

    The voltage model x += dt/2 ((v0 - R i0) + (v - R i)) - b dt (trapezoidal; b the
    integrator's input bias, below), eta = x - L i; the DC of eta removed (below);
    the exact radial correction of |eta| to the active flux lambda_a = lambda_m +
    (L_d - L_q) i_d (a logistic law in r^2, stable for any step); the PLL
    (:func:`pll_step`, natural frequency ``wn`` [rad/s]: :func:`pll_bandwidth`, which
    :func:`flux_pll_step` resolves) on eta. A degenerate flux restarts the observer.

    Rate of the radial correction: gamma = min(observer_rate, |omega_e| /
    OBSERVER_TURNS), so that it spans at least a third of an electrical radian. A
    voltage error du along the current (dead time, a wrong R; in the rotor frame
    along q) leaves, in steady state, the flux error e_d = du / omega_e along the
    flux, which the correction acts on, and e_q = gamma du / omega_e^2 across it,
    an angle error gamma / |omega_e| times the error's own ratio du / (lambda_m
    omega_e) to the back-EMF; at low speed a fixed gamma makes that ratio large,
    and its change with the speed in a ramp is a rate error (the IPM's 3-pu/s
    zero crossing with 2 us dead time: 49 % with gamma = observer_rate, 32 % with
    the limit; the Table 1 motor's ramp from 30 rad/s electrical 1.05 -> 0.46 %;
    the paper's motor at 60 rad/s electrical keeps its speed with L x1.3 or
    lambda_m x1.3, where it lost it at L x1.2 and lambda_m x1.1).

    DC rejection. A current sensor offset delta puts -L delta into eta and feeds the
    integrator -R delta; a voltage offset, or the dead-time voltage of a standing
    current (a drive at idle regulating out the offset), feeds it a constant too. The
    radial correction acts along eta only, so it balances a constant input b with a
    standing vector of about 2 |b| / observer_rate beside the rotating flux; its angle
    then wobbles at omega_e by |c| / lambda_m and the PLL's frequency with it
    (5 % at idle on the IPM with 1 % offsets, 22 % on the robot-joint motor). Two
    corrections, both learning only while |omega_e| offset_tau > OFFSET_TURNS (as
    the frequency methods' offsets):

    - the DC of eta, what its positive sequence y (a complex first-order filter
      centred at the PLL's frequency, memory FILTER_TURNS electrical radians, the
      filter of :func:`channel_step`) leaves, m = g (eta - e^{j omega_e dt} y[k-1]),
      g = 1 - exp(-dt/tau), tau = min(offset_tau, OFFSET_TURNS / |omega_e|), is taken
      out of x each step (x -= m: x stays bounded);
    - the bias b follows, over BIAS_TURNS electrical radians, what all corrections
      (the DC's and the radial one) take out of x per second,
      b += (1 - exp(-|omega_e| dt / BIAS_TURNS)) (x_integrated - x_corrected) / dt,
      so that in steady state the integrator gets no net input to correct and the
      standing vector goes to zero (type 2 against a constant input). b is reported
      (``flux_bias_alpha/beta`` [V]).
    """
    xr, xi, xh, pir, pii, pvr, pvi, ph, th, wp, yr, yi, dr, di = fx[:14]
    ns = fx[14:]
    sr = si = 0.0
    if u_dt > 0.0:
        noise, ns = noise_step(ns, dt, i1, i2, ntau, fl_i2, wp * min(dt, 1e6), NOISE_UP)
        sr, si = dead_time_sign(i1, i2, noise)
    if xh == 0.0 or ph == 0.0 or dt <= 0.0:
        if xh == 0.0:
            xr, xi, xh = ind * i1 + lam, ind * i2, 1.0
        return 0.0, 0.0, False, (xr, xi, xh, i1, i2, v1, v2, 1.0, th, wp, yr, yi, dr, di) + ns
    hh = 0.5 * dt
    xr = xr + hh * ((pvr - res * pir) + (v1 - res * i1)) - (dr + u_dt * sr) * dt
    xi = xi + hh * ((pvi - res * pii) + (v2 - res * i2)) - (di + u_dt * si) * dt
    x0r, x0i = xr, xi
    er = xr - ind * i1
    ei = xi - ind * i2
    r2 = er * er + ei * ei
    dead = restart_flux((xr, xi, xh, i1, i2, v1, v2, ph, th, wp, yr, yi, dr, di) + ns)
    if not r2 > 0.0:
        return 0.0, 0.0, False, dead
    i_d = (i1 * er + i2 * ei) / math.sqrt(r2)
    lam_a = max(lam + ld_lq * i_d, 0.1 * lam)
    learn = abs(wp) * off_tau > OFFSET_TURNS
    if wp != 0.0:
        # y: eta's positive sequence at the PLL's frequency (memory FILTER_TURNS
        # electrical radians), turned by one step; run below the learning speed too,
        # so that it has settled when the learning starts
        c, s = math.cos(wp * dt), math.sin(wp * dt)
        a = math.exp(-dt * abs(wp) / FILTER_TURNS)
        pr = c * yr - s * yi
        pi = s * yr + c * yi
        if learn:  # the DC beside it, out of x
            g = offset_gain(dt, wp, off_tau)
            mr = g * (er - pr)
            mi = g * (ei - pi)
            xr -= mr
            xi -= mi
            er -= mr
            ei -= mi
            r2 = er * er + ei * ei
            if not r2 > 0.0:
                return 0.0, 0.0, False, dead
        yr = a * pr + (1.0 - a) * er
        yi = a * pi + (1.0 - a) * ei
    lam2 = lam_a * lam_a
    rate_r = min(rate_obs, abs(wp) / OBSERVER_TURNS)
    den = r2 + (lam2 - r2) * math.exp(-rate_r * dt)
    if den == 0.0:
        return 0.0, 0.0, False, dead
    r2_new = lam2 * r2 / den
    ratio = r2_new / r2
    if ratio < 0.0:
        return 0.0, 0.0, False, dead
    sc = math.sqrt(ratio)
    er *= sc
    ei *= sc
    if math.isinf(th) or r2_new == 0.0:
        return 0.0, 0.0, False, dead
    if learn:
        # the bias: what the corrections (fold and radial) take out of x per second
        g = -math.expm1(-dt * abs(wp) / BIAS_TURNS)
        dr -= g * (ind * i1 + er - x0r) / dt
        di -= g * (ind * i2 + ei - x0i) / dt
    # eta before this step: the entry flux minus L i of the previous sample
    e0r = fx[0] - ind * pir
    e0i = fx[1] - ind * pii
    rate, th, w = pll_step(th, wp, er, ei, math.sqrt(r2_new), e0r, e0i, dt, wn)
    state = (ind * i1 + er, ind * i2 + ei, 1.0, i1, i2, v1, v2, 1.0, th, w, yr, yi, dr, di)
    return rate / n_p, 1.0, True, state + ns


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
    z1, z2, lacc, lw = tr[12], tr[13], tr[14], tr[15]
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
    log_bw = tr[2]
    speed = max(abs(tr[0]), abs(tr[8]))
    hh = max(h, 1e-12)
    w_f = min(max(BW_TURNS * n_p * speed, fast_min, bw_min), 0.5 / hh)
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
    log_bw = tr[2]
    h = min(dt, 1e6)
    bw = gain if gain > 0.0 else (bw_min if math.isnan(log_bw) else math.exp(log_bw))
    d = math.exp(-bw * h)
    state = tr[:1] + (tr[1] * d,) + tr[2:9] + (tr[9] * d,) + tr[10:]
    return tr[0], tr[11], state


def tracker_step(
    tr, dt, z, var, excited, delay, gain, budget, bw_min, n_p, ntau, rls, forget, fast_min, z_raw
):
    """The speed law of one sample: (omega_hat, bandwidth in use, new tracker state).

    With ``gain`` > 0 one alpha-beta law at that bandwidth (the RLS line, memory
    forgetting_tau or RLS_TURNS/gain, keeps a fast law at ``gain`` as its guard).
    Without, two: a fast alpha-beta law at w_f = BW_TURNS |omega_e| and the slow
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
        tau = forget if forget > 0.0 else RLS_TURNS / w_s
        # weights: the measured rate noise (slowly varying), not the per-sample
        # SNR model, which follows the harmonics' phase and would bias the line
        ws, al, big_w, tbar, zbar, stt, stz = rls_line(
            big_w, tbar, zbar, stt, stz, al, h, z, r_bar, delay, tau
        )
        if not math.isfinite(ws):  # degenerate sums: start the fit again
            ws, al, big_w, tbar, zbar, stt, stz = tr[0], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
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


def comb_step(hist, cb, z, dt, w_b, excited, auto):
    """One rate through the low-speed harmonic comb (module docstring, step 4):
    (rate, its extra delay [s], new comb state). ``hist`` (COMB_SAMPLES prefix
    sums) is updated in place; ``w_b`` [rad/s electrical] sets its length and blend.
    Not ``auto`` (an explicit gain): the rate as it is."""
    head, count = cb[0], cb[1]
    rest = cb[2:]
    if not excited:
        return z, 0.0, (head, 0.0) + rest
    n_hist = hist.shape[0]
    k = int(head)
    s_new = hist[k] + z
    k = (k + 1) % n_hist
    hist[k] = s_new
    count += 1.0  # rates since the signals appeared
    if abs(s_new) > 1e8:  # rebase: the differences stay, the sums stay small
        for j in range(n_hist):
            hist[j] -= s_new
    beta = min(max(2.0 - BW_TURNS * abs(w_b) / FAST_MIN, 0.0), 1.0)
    beta *= min(count * dt * FAST_MIN / COMB_SETTLE, 1.0)  # count dt: the time t_s
    if beta == 0.0 or not dt > 0.0 or not auto:
        return z, 0.0, (float(k), count) + rest
    span = COMB_MAX
    if abs(w_b) * COMB_MAX * COMB_HARMONIC > 2.0 * math.pi:
        span = 2.0 * math.pi / (COMB_HARMONIC * abs(w_b))
    n = min(math.floor(span / dt + 0.5), count, n_hist - 1.0)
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
    w_c = n_p * tr[8]  # the fast (alpha-beta) estimate
    r_i, s_i, a_i, ch_i, n_i = channel_step(
        ch_i, n_i, dt, safe_dt, i1, i2, w_c, p_filter_t, p_off_tau, n_p, thr, ntau, floor_i2
    )
    r_v, s_v, a_v, ch_v, n_v = channel_step(
        ch_v, n_v, dt, safe_dt, v1, v2, w_c, p_filter_t, p_off_tau, n_p, thr, ntau, floor_v2
    )
    a = max(a_i, a_v)
    z, var, excited = fuse(r_i, s_i, r_v, s_v, a, n_p, safe_dt, thr)
    # the comb's speed: in a fast start the rates show the speed before the law does
    w_b = max(abs(w_c), n_p * abs(z))
    h = min(dt, 1e6)
    zc, lag, cb = comb_step(hist, cb, z, h, w_b, excited, gain <= 0.0)
    # the phase increment over [t - dt, t] is the rate at t - dt/2
    delay = 0.5 * h + lag
    # the fast law's prediction of this rate (its residual is what the canceller sees)
    zc, cb = ripple_step(cb, zc, h, w_c, tr[8] + tr[9] * (h - delay), excited, gain <= 0.0)
    w, bw, tr = tracker_step(
        tr, dt, zc, var, excited, delay, gain, budget, bw_min, n_p, ntau, rls, forget, FAST_MIN, z
    )
    return w, excited, z, var, bw, ch_i, ch_v, n_i, n_v, tr, cb


def flux_pll_step(
    fx,
    tr,
    dt,
    i1,
    i2,
    v1,
    v2,
    ind,
    res,
    lam,
    ld_lq,
    rate_obs,
    wn,
    n_p,
    off_tau,
    ntau,
    fl_i2,
    u_dt,
    gain,
    budget,
    bw_min,
):
    """One sample of ``flux_pll``: the observer and PLL (:func:`flux_step`), whose
    frequency [rad/s mechanical] is the rate the speed law of the frequency methods
    (:func:`tracker_step`: type 2, bandwidth from the rates' measured noise, the
    fast law at least PLL_MIN) tracks. The PLL's frequency is its state now (no
    delay). Returns (omega_hat, rate, ok, bandwidth, flux state, tracker state).
    """
    # the PLL's natural frequency: its speed's rule, raised by the law's acceleration
    w_n = pll_bandwidth(wn, fx[9], tr[9] * n_p)
    z, _, ok, fx = flux_step(
        fx, dt, i1, i2, v1, v2, ind, res, lam, ld_lq, rate_obs, w_n, n_p, off_tau, ntau, fl_i2, u_dt
    )
    if not abs(z) < MAX_SPEED:  # degenerate (compiled, NaN where Python raises): restart
        z, ok, fx = 0.0, False, restart_flux(fx)
    w, bw, tr = tracker_step(
        tr, dt, z, 0.0, ok, 0.0, gain, budget, bw_min, n_p, ntau, False, 0.0, PLL_MIN, z
    )
    return w, z, ok, bw, fx, tr
