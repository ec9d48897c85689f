"""flux_pll's flux observer (Ortega, active flux for salient motors), its DC rejection,
dead-time compensation and frequency-assisted PLL, feeding the type-2 speed law
(:mod:`.speed_law`). Equations: :func:`flux_step` and :func:`pll_step`.
"""

from __future__ import annotations

import math

from .constants import (
    BIAS_RADIANS,
    BW_FRACTION,
    DEAD_TIME_FADE,
    FILTER_RADIANS,
    MAX_SPEED,
    NOISE_UP,
    OBSERVER_RADIANS,
    OFFSET_RADIANS,
    PLL_ANGLE,
    PLL_MIN,
)
from .frontend import NOISE, fresh_noise, noise_step, offset_gain
from .speed_law import TR_FAST_ALPHA, tracker_step

#: flux_pll's observer state, a tuple of floats; its slots, in order (then the
#: current's noise state, :func:`noise_step`, for the dead-time voltage's signs):
(
    FX_X_RE,  # the integrated flux x [Wb]
    FX_X_IM,
    FX_X_HAVE,  # 1 once x holds a value
    FX_I_RE,  # the previous sample's current [A]
    FX_I_IM,
    FX_V_RE,  # and voltage [V]
    FX_V_IM,
    FX_PREV_HAVE,  # 1 once there is a previous sample
    FX_THETA,  # the PLL's angle [rad electrical]
    FX_PLL_FREQ,  # and its integrator's frequency [rad/s electrical]
    FX_Y_RE,  # eta's positive sequence y [Wb]
    FX_Y_IM,
    FX_BIAS_RE,  # the integrator's input bias b [V]
    FX_BIAS_IM,
    FX_NOISE,  # the first of the current's noise state's NOISE slots
) = range(15)
FLUX = FX_NOISE + NOISE


def pll_bandwidth(wn, w_pll, acc_e):
    """Natural frequency of flux_pll's PLL [rad/s]: ``pll_bandwidth``, or for 0 the
    electrical-speed rule of the frequency methods, BW_FRACTION |omega_e| (at least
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
    w = max(PLL_MIN, BW_FRACTION * abs(w_pll))
    a = abs(acc_e) / PLL_ANGLE
    if a > w * w:  # a comparison, so that a NaN acceleration leaves the speed's rule
        w = math.sqrt(a)
    return w


def hold_fraction(delay, dt):
    """Where in the step [t_k-1, t_k] the recorded voltages act: the voltage the
    observers integrate over it is v[k-1] + f (v[k] - v[k-1]), f = 1/2 - min(delay,
    dt/2) / dt. A point sample of a continuous voltage (``voltage_delay`` 0): f = 1/2,
    the trapezoid; a reference held over the period after its stamp (delay dt/2, the
    mean of the hold: the suite's FOC simulator records that): f = 0, the held voltage
    itself, exact. A longer delay (a drive recording the reference it applies a
    period later: 1.5 dt) is the held voltage plus :func:`angle_lead`."""
    if not dt > 0.0:
        return 0.5
    return 0.5 - min(max(delay, 0.0), 0.5 * dt) / dt


def angle_lead(delay, dt):
    """The part of the recorded voltage's delay [s] that :func:`hold_fraction` does not
    place: the observers' angle leads the rotor's by omega_e times it, which the
    reported angle has taken out."""
    return max(delay - 0.5 * dt, 0.0) if dt > 0.0 else max(delay, 0.0)


def step_place(delay, dt):
    """Where the step [t_k-1, t_k] the observers integrate sits against the samples, for a
    recorded voltage of delay ``delay`` [s]: (f, rest, g). f is :func:`hold_fraction`
    (the voltage v[k-1] + f (v[k] - v[k-1])); rest = :func:`angle_lead` / dt, how many
    periods later than the samples' the step's flux is (so the current it pairs with is
    i + rest (i - i[k-1])); g = min(f + rest, 1), where between the two samples the
    phases' signs the inverter switched on lie (the dead-time voltage's)."""
    f = hold_fraction(delay, dt)
    rest = angle_lead(delay, dt) / dt if dt > 0.0 else 0.0
    return f, rest, min(f + rest, 1.0)


def pll_step(th, wp, er, ei, r, e0r, e0i, dt, wn):
    """flux_pll's PLL on the flux vector eta = er + j ei (|eta| = r), one sample.

    Type 2 (PI): the angle predicted for this sample theta_p = theta + w dt (theta
    and w the previous sample's), e = sin(angle(eta) - theta_p), w += w_n^2 e dt,
    theta = theta_p + 2 w_n e dt: theta advances by (w + 2 w_n e) dt a sample, and
    that frequency is the output (the integrator alone lags a ramp of acceleration a
    by 2 a / w_n). ``th`` is the angle at the sample (corrected by its own error):
    the same loop as advancing theta to the next sample at once, which left the
    reported angle a sample ahead of the rotor's (omega_e / f_s: 5 degrees at 1 pu on
    the traction bench). Frequency-assisted: the integrator is also pulled towards
    the flux's own rotation rate angle(eta conj(eta_prev)) / dt with bandwidth w_n, so
    the loop acquires lock from any start (a PLL alone pulls in only within a few w_n;
    ``wn`` is w_n, :func:`pll_bandwidth`). Returns (rate [rad/s electrical], theta, w).
    """
    tp = th + wp * dt
    err = (ei * math.cos(tp) - er * math.sin(tp)) / r
    cr = er * e0r + ei * e0i
    ci = ei * e0r - er * e0i
    if cr != 0.0 or ci != 0.0:
        wp += -math.expm1(-wn * dt) * (math.atan2(ci, cr) / dt - wp)
    w = wp + wn * wn * err * dt
    rate = w + 2.0 * wn * err
    th = (tp + 2.0 * wn * err * dt) % (2.0 * math.pi)
    return rate, th, w


def fresh_flux(w_pll: float) -> tuple:
    """flux_pll observer state before any sample, the PLL at w_pll [rad/s electrical]."""
    return (0.0,) * 9 + (w_pll,) + (0.0,) * 4 + fresh_noise()


def restart_flux(fx):
    """flux_pll's state after a degenerate flux: the observer starts again from the
    next sample (flux and previous sample marked absent, the DC filter and the bias
    forgotten); the PLL and the current's noise estimate go on."""
    # slices by number (numba slices tuples by literals): FX_X_HAVE, FX_PREV_HAVE, the
    # positive sequence and the bias zeroed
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
    fx,
    dt,
    i1,
    i2,
    v1,
    v2,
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
):
    """One sample of flux_pll's observer, DC rejection and PLL: (psi, phi, ok, state).

    The voltage model x += dt (v0 + f (v - v0)) - dt/2 R (i0 + i) - b dt (f the
    recorded voltage's place in the step, :func:`hold_fraction`: 1/2 the trapezoid;
    b the integrator's input bias, below), eta = x - L i; the DC of eta removed (below);
    the correction of eta towards the active flux (below); the PLL
    (:func:`pll_step`, natural frequency ``wn`` [rad/s]: :func:`pll_bandwidth`, which
    :func:`flux_pll_step` resolves) on eta. A degenerate flux restarts the observer.

    The correction: a normalised gradient step on h = |eta| - lambda_a(u), the
    distance of eta from the active flux lambda_a(u) = lambda_m + (L_d - L_q) i.u that
    its own direction u = eta / |eta| implies (i_d = i.u). Along eta, |eta| moves to
    lambda_a by the exact logistic step in r^2 (stable for any step) at the rate
    gamma / (1 + q^2); across it, by q times that step's fraction of h, q = (L_d - L_q)
    i_q / |eta| (i_q = i.(j u)) the slope of lambda_a along eta's angle over |eta|.
    Why across: in the rotor frame the flux error e = a + j b (b = lambda_a times the
    angle error) obeys a' = omega_e b - c_a, b' = -omega_e a - c_b for a correction
    (c_a, c_b). A correction along eta alone (c_b = 0, c_a = gamma h, h = a - p b,
    p = (L_d - L_q) i_q / lambda_a) has det = omega_e (omega_e + gamma p): for p < 0
    (motoring, L_d < L_q) it is unstable wherever gamma |p| > |omega_e|, which the
    traction IPMSM of config/foc_traction.yaml (p = -0.72 at 144 A) meets at every
    speed below 0.4 pu: given the true model its angle slid to 90 degrees at every
    torque step and stayed (a small eta across the current; 33-85 % in the speed). The
    gradient step, (c_a, c_b) = gamma h (1, -p) / (1 + p^2), has trace -gamma and det
    omega_e^2 for every p: the non-salient observer's modes at every load, the slowest at
    (gamma - sqrt(gamma^2 - 4 omega_e^2)) / 2 (``test_flux_pll.py``, within 4 %). A
    non-salient motor (q = 0) gets the radial step as before, to the bit.

    Rate of the radial correction: gamma = min(observer_rate, |omega_e| /
    OBSERVER_RADIANS), so that it spans at least a third of an electrical radian. A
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
    corrections, both learning only while |omega_e| offset_tau > OFFSET_RADIANS (as
    the frequency methods' offsets):

    - the DC of eta, what its positive sequence y (a complex first-order filter
      centred at the PLL's frequency, memory FILTER_RADIANS electrical radians, the
      filter of :func:`channel_step`) leaves, m = g (eta - e^{j omega_e dt} y[k-1]),
      g = 1 - exp(-dt/tau), tau = min(offset_tau, OFFSET_RADIANS / |omega_e|), is taken
      out of x each step (x -= m: x stays bounded);
    - the bias b follows, over BIAS_RADIANS electrical radians, what all corrections
      (the DC's and the radial one) take out of x per second,
      b += (1 - exp(-|omega_e| dt / BIAS_RADIANS)) (x_integrated - x_corrected) / dt,
      so that in steady state the integrator gets no net input to correct and the
      standing vector goes to zero (type 2 against a constant input). b is reported
      (``flux_bias_alpha/beta`` [V]).
    """
    xr, xi, xh, pir, pii, pvr, pvi, ph, th, wp, yr, yi, dr, di = fx[:14]
    ns = fx[14:]  # FX_NOISE on
    # the step's place: its voltage, the current its flux pairs with, the signs
    f, rest, g = step_place(delay, dt)
    ier, iei = i1 + rest * (i1 - pir), i2 + rest * (i2 - pii)
    sr = si = 0.0
    if u_dt > 0.0:
        noise, ns = noise_step(ns, dt, i1, i2, ntau, fl_i2, wp * min(dt, 1e6), NOISE_UP)
        # the phases' signs where the step's voltage is: the previous sample's for a
        # held voltage (the inverter switched on them), between the two for point samples
        s0r, s0i = dead_time_sign(pir, pii, noise)
        s1r, s1i = dead_time_sign(i1, i2, noise)
        sr, si = s0r + g * (s1r - s0r), s0i + g * (s1i - s0i)
    if xh == 0.0 or ph == 0.0 or dt <= 0.0:
        if xh == 0.0:
            xr, xi, xh = L * i1 + lambda_m, L * i2, 1.0
        return 0.0, 0.0, False, (xr, xi, xh, i1, i2, v1, v2, 1.0, th, wp, yr, yi, dr, di) + ns
    hh = 0.5 * dt
    xr = xr + dt * (pvr + f * (v1 - pvr)) - hh * R * (pir + i1) - (dr + u_dt * sr) * dt
    xi = xi + dt * (pvi + f * (v2 - pvi)) - hh * R * (pii + i2) - (di + u_dt * si) * dt
    x0r, x0i = xr, xi
    er = xr - L * ier
    ei = xi - L * iei
    r2 = er * er + ei * ei
    dead = restart_flux((xr, xi, xh, i1, i2, v1, v2, ph, th, wp, yr, yi, dr, di) + ns)
    if not r2 > 0.0:
        return 0.0, 0.0, False, dead
    # the current along eta (i_d) and across it (i_q); the active flux's magnitude there
    # (lam_raw; its target kept positive) and its slope along eta's angle, (L_d - L_q) i_q
    r = math.sqrt(r2)
    i_d = (ier * er + iei * ei) / r
    i_q = (iei * er - ier * ei) / r
    lam_raw = lambda_m + ld_lq * i_d
    lam_a = max(lam_raw, 0.1 * lambda_m)
    learn = abs(wp) * off_tau > OFFSET_RADIANS
    if wp != 0.0:
        # y: eta's positive sequence at the PLL's frequency (memory FILTER_RADIANS
        # electrical radians), turned by one step; run below the learning speed too,
        # so that it has settled when the learning starts
        c, s = math.cos(wp * dt), math.sin(wp * dt)
        a = math.exp(-dt * abs(wp) / FILTER_RADIANS)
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
    # the normalised gradient of h = |eta| - lambda_a(angle): along eta, and q across it
    r = math.sqrt(r2)
    q = ld_lq * i_q / r
    rate_r = min(rate_obs, abs(wp) / OBSERVER_RADIANS) / (1.0 + q * q)
    den = r2 + (lam2 - r2) * math.exp(-rate_r * dt)
    if den == 0.0:
        return 0.0, 0.0, False, dead
    r2_new = lam2 * r2 / den
    ratio = r2_new / r2
    if ratio < 0.0:
        return 0.0, 0.0, False, dead
    sc = math.sqrt(ratio)
    # across eta: q times the radial step's fraction of h (as an angle: bounded)
    phi = math.atan2(q * -math.expm1(-rate_r * dt) * (r - lam_raw), r * sc)
    cphi, sphi = math.cos(phi) * sc, math.sin(phi) * sc
    er, ei = cphi * er - sphi * ei, sphi * er + cphi * ei
    if math.isinf(th) or r2_new == 0.0:
        return 0.0, 0.0, False, dead
    if learn:
        # the bias: what the corrections (fold and radial) take out of x per second
        g = -math.expm1(-dt * abs(wp) / BIAS_RADIANS)
        dr -= g * (L * ier + er - x0r) / dt
        di -= g * (L * iei + ei - x0i) / dt
    # eta before this step: the entry flux minus L i of the previous sample
    e0r = fx[FX_X_RE] - L * pir
    e0i = fx[FX_X_IM] - L * pii
    rate, th, w = pll_step(th, wp, er, ei, math.sqrt(r2_new), e0r, e0i, dt, wn)
    state = (L * ier + er, L * iei + ei, 1.0, i1, i2, v1, v2, 1.0, th, w, yr, yi, dr, di)
    return rate / n_p, 1.0, True, state + ns


def flux_pll_step(
    fx,
    tr,
    dt,
    i1,
    i2,
    v1,
    v2,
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
):
    """One sample of ``flux_pll``: the observer and PLL (:func:`flux_step`), whose
    frequency [rad/s mechanical] is the rate the speed law of the frequency methods
    (:func:`tracker_step`: type 2, bandwidth from the rates' measured noise, the
    fast law at least PLL_MIN) tracks. The PLL's frequency is its state now (no
    delay). Returns (omega_hat, rate, ok, bandwidth, flux state, tracker state).
    """
    # the PLL's natural frequency: its speed's rule, raised by the law's acceleration
    w_n = pll_bandwidth(wn, fx[FX_PLL_FREQ], tr[TR_FAST_ALPHA] * n_p)
    z, _, ok, fx = flux_step(
        fx,
        dt,
        i1,
        i2,
        v1,
        v2,
        L,
        R,
        lambda_m,
        ld_lq,
        rate_obs,
        w_n,
        n_p,
        off_tau,
        ntau,
        fl_i2,
        u_dt,
        delay,
    )
    if not abs(z) < MAX_SPEED:  # degenerate (compiled, NaN where Python raises): restart
        z, ok, fx = 0.0, False, restart_flux(fx)
    w, bw, tr = tracker_step(
        tr, dt, z, 0.0, ok, 0.0, gain, budget, bw_min, n_p, ntau, False, 0.0, PLL_MIN, z
    )
    return w, z, ok, bw, fx, tr


#: The functions of this module that the kernel compiles.
COMPILED = (
    "pll_bandwidth",
    "hold_fraction",
    "angle_lead",
    "step_place",
    "pll_step",
    "restart_flux",
    "dead_time_sign",
    "flux_step",
    "flux_pll_step",
)
