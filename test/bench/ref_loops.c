/* Compiled reference loops of the five estimators (the benchmarks' yardstick).
 * The same work as the estimators (test/reference_loops.py for paper):
 * input checks, noise floors (bias-corrected geometric mean of second differences),
 * regression, exact-step gradient law or RLS, running variance, residual; flux_pll's
 * observer and PLL. Built by bench_core.py with cc -O2. */
#include <complex.h>
#include <math.h>
#include <stddef.h>

#define MAX_INPUT 1e12
#define MAX_SPEED 1e9
#define MAX_STEP 1e6
#define WARM_UP 32
#define EXP_GAMMA 1.7810724179901979

typedef struct {
    double tau, floor2, s, w;
    double complex x1, x2;
    int have, count;
} noise_t;

static void noise_init(noise_t *n, double tau, double floor) {
    n->tau = tau;
    n->floor2 = floor * floor;
    n->s = n->w = 0.0;
    n->x1 = n->x2 = 0;
    n->have = n->count = 0;
}

static double noise_step(noise_t *n, double dt, double complex x) {
    double out = INFINITY;
    if (n->have >= 2) {
        double complex d2 = x - 2.0 * n->x1 + n->x2;
        double e = fmax((creal(d2) * creal(d2) + cimag(d2) * cimag(d2)) / 6.0, n->floor2);
        double c = 1.0 - exp(-fmax(dt, 0.0) / n->tau);
        n->s = (1.0 - c) * n->s + c * log(e);
        n->w = (1.0 - c) * n->w + c;
        if (++n->count >= WARM_UP) out = fmax(exp(n->s / n->w) * EXP_GAMMA, n->floor2);
    }
    n->x2 = n->x1;
    n->x1 = x;
    if (n->have < 2) n->have++;
    return out;
}

static int valid(double t, double a, double b, double c, double d) {
    return isfinite(t) && fabs(a) < MAX_INPUT && fabs(b) < MAX_INPUT && fabs(c) < MAX_INPUT &&
           fabs(d) < MAX_INPUT;
}

/* The RLS law of paper_rls / frequency_rls (estimators/rls.py) on an excited sample:
 * forgetting exp(-dt/F), weight phi^2 / S with S the running geometric mean of phi^2. */
typedef struct {
    double F, re, im, log_s;
    int have_log_s;
} rls_t;

static double rls_step(rls_t *l, double dt, double target, double phi) {
    double a = exp(-dt / l->F), phi2 = phi * phi, wt;
    if (phi2 == 1.0 && (!l->have_log_s || l->log_s == 0.0)) {
        l->log_s = 0.0;
        wt = 1.0;
    } else {
        double lp = log(phi2);
        if (!l->have_log_s) {
            l->log_s = lp;
        } else {
            double b = exp(-dt / (0.25 * l->F));
            l->log_s = b * l->log_s + (1.0 - b) * lp;
        }
        wt = exp(lp - l->log_s);
    }
    l->have_log_s = 1;
    l->re = a * l->re + wt * target;
    l->im = a * l->im + wt;
    return l->re / l->im;
}

/* The law on an excited sample: the exact-step gradient law with gain k (l NULL) or RLS. */
static double law(rls_t *l, double k, double w, double dt, double target, double phi) {
    if (l) return rls_step(l, dt, target, phi);
    double omd = -expm1(-k * phi * phi * dt);
    return (1.0 - omd) * w + omd * target;
}

static double paper_core(long n, const double *t, const double *i_ab, const double *v_ab,
                         double L, double lambda_m, double n_p, double k, rls_t *l,
                         double omega0, double snr, double tau, double *out, double *res) {
    double w = omega0, var = 0.0, t_prev = 0.0;
    int have_prev = 0;
    noise_t ni, nv;
    noise_init(&ni, 0.1, 1e-6);
    noise_init(&nv, 0.1, 1e-6);
    for (long m = 0; m < n; ++m) {
        double i1 = i_ab[2 * m], i2 = i_ab[2 * m + 1], v1 = v_ab[2 * m], v2 = v_ab[2 * m + 1];
        if (!valid(t[m], i1, i2, v1, v2) || (have_prev && t[m] <= t_prev)) {
            out[m] = w;
            res[m] = 0.0;
            continue;
        }
        double dt = have_prev ? fmin(t[m] - t_prev, MAX_STEP) : 0.0;
        t_prev = t[m];
        have_prev = 1;
        double noise_i = noise_step(&ni, dt, i1 + I * i2), noise_v = noise_step(&nv, dt, v1 + I * v2);
        double a_i = sqrt(i1 * i1 + i2 * i2), a_v = sqrt(v1 * v1 + v2 * v2), psi = 0, phi = 0;
        if (a_i > 0 && a_v > 0) {
            psi = (i2 * v1 - i1 * v2) / a_i;
            phi = n_p * (lambda_m * (psi / a_v) - L * a_i);
        }
        int above = a_i * a_i > snr * snr * noise_i && a_v * a_v > snr * snr * noise_v;
        if (above && phi != 0 && fabs(psi / phi) < MAX_SPEED) {
            double target = psi / phi, x = dt / tau;
            w = law(l, k, w, dt, target, phi);
            var = exp(-x) * var - expm1(-x) * (target - w) * (target - w);
        }
        out[m] = w;
        res[m] = psi - w * phi;
    }
    return var;
}

/* The frequency methods (sensorless_speed/tracking.py): per signal an offset estimate,
 * a positive-sequence filter centred at the fast law, the rotation rate and its SNR
 * against a noise floor taken along the rotation (rising NOISE_UP times faster than it
 * falls); the fused rate, its noise measured from its second differences; a fast and a
 * slow alpha-beta law (or a weighted line fit, rls) held in a tube around the fast one. */
#define OFFSET_RADIANS 20.0
#define FILTER_RADIANS 2.0
#define BW_FRACTION 0.25
#define BIAS_RADIANS 10.0
#define OBSERVER_RADIANS (1.0 / 3.0)
#define FAST_MIN 20.0
#define PLL_MIN 50.0
#define PLL_ANGLE 0.01
#define BW_SMOOTH 5.0
#define RLS_TIME_CONSTANTS 2.0
#define TUBE 3.0
#define NOISE_UP 10.0
#define EXP_LOG_CHI2 3.5622757
#define COMB_HARMONIC 6.0
#define COMB_MAX 0.05
#define COMB_SAMPLES 1024
#define COMB_SETTLE 4.0
#define RIPPLE_WIDTH (1.0 / 3.0)
#define RIPPLE_SETTLE 6.0

static double noise_rot(noise_t *n, double dt, double complex x, double rot) {
    double out = INFINITY;
    if (n->have >= 2) {
        double complex r = cos(rot) + I * sin(rot);
        double complex d2 = rot == 0.0 ? x - 2.0 * n->x1 + n->x2
                                       : x - 2.0 * (r * n->x1) + (r * r) * n->x2;
        double e = fmax((creal(d2) * creal(d2) + cimag(d2) * cimag(d2)) / 6.0, n->floor2);
        double c = 1.0 - exp(-fmax(dt, 0.0) / n->tau);
        double le = log(e);
        if (n->w > 0.0 && le * n->w > n->s) c = fmin(1.0, NOISE_UP * c);
        n->s = (1.0 - c) * n->s + c * le;
        n->w = (1.0 - c) * n->w + c;
        if (++n->count >= WARM_UP) {
            n->count = WARM_UP;
            double r_ = n->s / n->w;
            out = r_ > 709.0 ? INFINITY : fmax(exp(r_) * EXP_GAMMA, n->floor2);
        }
    }
    n->x2 = n->x1;
    n->x1 = x;
    if (n->have < 2) n->have++;
    return out;
}

typedef struct {
    double complex m, y;
    int have;
    double evidence; /* that the signal is there (a CUSUM of log-likelihood ratios) */
    noise_t nz;
} channel_t;

/* one signal: its rate [rad/s mech] into *rate, its SNR returned, a into *a */
static double channel(channel_t *c, double dt, double safe_dt, double complex z, double w_c,
                      double T0, double off_tau, double n_p, double thr, double *rate,
                      double *a_out) {
    double h = fmin(dt, 1e6);
    if (c->have && fabs(w_c) * off_tau > OFFSET_RADIANS) {
        double g = -expm1(-h * fmax(1.0 / off_tau, fabs(w_c) / OFFSET_RADIANS));
        c->m += g * (z - c->m - (cos(w_c * h) + I * sin(w_c * h)) * c->y);
    }
    double complex x = z - c->m;
    double noise = noise_rot(&c->nz, dt, z, w_c * h);
    *rate = 0.0;
    *a_out = 0.0;
    if (!c->have) {
        c->y = x;
        c->have = 1;
        c->evidence = 0.0;
        return 0.0;
    }
    double T = fabs(w_c) * T0 > FILTER_RADIANS ? FILTER_RADIANS / fabs(w_c) : T0;
    double a = exp(-h / T);
    double complex yn = a * (cos(w_c * h) + I * sin(w_c * h)) * c->y + (1.0 - a) * x;
    double complex prod = yn * conj(c->y);
    *rate = carg(prod) / (n_p * safe_dt);
    *a_out = a;
    /* is x the signal y predicts, or noise alone? log p(signal) / p(noise) of this sample,
     * accumulated as evidence for "signal" within [0, 2 thr] */
    double complex pred = (cos(w_c * h) + I * sin(w_c * h)) * c->y;
    double x2 = creal(x) * creal(x) + cimag(x) * cimag(x);
    double e2 = creal(x - pred) * creal(x - pred) + cimag(x - pred) * cimag(x - pred);
    double llr = noise > 0.0 ? (x2 - e2) / noise : (e2 < x2 ? INFINITY : (e2 > x2 ? -INFINITY : 0.0));
    c->evidence = fmin(fmax(c->evidence + llr, 0.0), 2.0 * thr);
    double snr = 0.0;
    if (c->evidence >= thr && noise < INFINITY) snr = cabs(prod) / (noise * (1.0 - a) / (1.0 + a));
    c->y = yn;
    return snr;
}

static double ab_step(double *om, double *al, double h, double z, double delay, double w) {
    double p = exp(-w * h);
    if (w * h > 1.0) *al = 0.0;
    double op = *om + *al * h, e = z - (op - *al * delay);
    *om = op + (1.0 - p * p) * e;
    if (h > 0.0) *al += (1.0 - p) * (1.0 - p) * e / h;
    return *om;
}

/* The speed law (tracking.tracker_step): the rates' noise from their second
 * differences, a fast and a slow alpha-beta law (or a weighted line fit, rls) held in a
 * tube around the fast one; gain > 0 fixes the bandwidth. */
typedef struct {
    double ws, al, log_bw, wf, af, r_bar, W, tbar, zbar, stt, stz, z1, z2, lacc, lw;
} tracker_t;

static void tracker_init(tracker_t *k, double omega0) {
    *k = (tracker_t){omega0, 0.0, NAN, omega0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                     0.0, 0.0, 0.0, -1.0};
}

static void tracker_hold(tracker_t *k, double h, double gain, double bw_min) {
    double bw = gain > 0.0 ? gain : (isnan(k->log_bw) ? bw_min : exp(k->log_bw));
    double d = exp(-bw * h);
    k->al *= d;
    k->af *= d;
}

/* z_raw: the rate whose second differences measure the noise (before the comb). */
static double tracker(tracker_t *k, double h, double z, double z_raw, double vmod,
                      double delay, double gain, int rls, double forget, double budget,
                      double bw_min, double fast_min, double n_p, double ntau) {
    if (k->lw == -1.0) {
        k->r_bar = vmod;
        k->z1 = z_raw;
        k->lw = -0.5;
    } else if (k->lw == -0.5) {
        k->r_bar = vmod;
        k->z2 = k->z1;
        k->z1 = z_raw;
        k->lw = 0.0;
    } else {
        double d2 = z_raw - 2.0 * k->z1 + k->z2, g = -expm1(-h / ntau);
        k->lacc = (1.0 - g) * k->lacc + g * log(fmax(d2 * d2 / 6.0, 1e-300));
        k->lw = (1.0 - g) * k->lw + g;
        k->r_bar = k->lw > 0.0 ? exp(k->lacc / k->lw) * EXP_LOG_CHI2 : vmod;
        k->z2 = k->z1;
        k->z1 = z_raw;
    }
    double w_s, w_f, r_bar = k->r_bar;
    if (gain > 0.0) {
        w_s = w_f = gain;
        k->log_bw = log(gain);
    } else {
        double speed = fmax(fabs(k->ws), fabs(k->wf)), hh = fmax(h, 1e-12);
        w_f = fmin(fmax(fmax(BW_FRACTION * n_p * speed, fast_min), bw_min), 0.5 / hh);
        double e = budget * speed;
        double w = r_bar > 0.0 ? e * e / (1.25 * r_bar * hh) : w_f;
        w = fmin(fmax(w, bw_min), w_f);
        if (isnan(k->log_bw)) k->log_bw = log(w);
        else k->log_bw += -expm1(-exp(k->log_bw) * hh / BW_SMOOTH) * (log(w) - k->log_bw);
        w_s = exp(k->log_bw);
    }
    double om;
    if (rls) {
        double ftau = forget > 0.0 ? forget : RLS_TIME_CONSTANTS / w_s, fa = exp(-h / ftau);
        double wt = 1.0 / r_bar, old = fa * k->W;
        k->W = old + wt;
        double dtau = -delay - (k->tbar - h), dz = z - k->zbar, f = wt / k->W,
               c = wt * old / k->W;
        k->tbar = (k->tbar - h) + f * dtau;
        k->zbar += f * dz;
        k->stt = fa * k->stt + c * dtau * dtau;
        k->stz = fa * k->stz + c * dtau * dz;
        if (k->stt > 0.0) k->al = k->stz / k->stt;
        om = k->zbar - k->al * k->tbar;
        if (!isfinite(om)) {
            om = k->ws;
            k->al = k->W = k->tbar = k->zbar = k->stt = k->stz = 0.0;
        }
    } else {
        om = k->ws;
        ab_step(&om, &k->al, h, z, delay, w_s);
    }
    if (gain > 0.0 && !rls) {
        k->wf = om;
        k->af = k->al;
    } else {
        ab_step(&k->wf, &k->af, h, z, delay, w_f);
        double band = TUBE * sqrt(1.25 * r_bar * h * w_f);
        if (om < k->wf - band || om > k->wf + band) {
            om = om < k->wf - band ? k->wf - band : k->wf + band;
            k->al = 0.0;
            if (rls) {
                double q = exp(-w_f * h);
                k->W *= q;
                k->stt *= q;
                k->stz *= q;
            }
        }
    }
    k->ws = om;
    return om;
}

/* The low-speed harmonic comb (tracking.comb_step): prefix sums of the fused rates in a
 * ring; the mean over one period of the 6th harmonic, blended in at the fast law's floor. */
typedef struct {
    double hist[COMB_SAMPLES];
    long head, count;
    double th, cr, ci; /* the ripple canceller's angle and phasor */
} comb_t;

static double comb(comb_t *c, double z, double h, double w_b, int autom, double *lag) {
    *lag = 0.0;
    double s_new = c->hist[c->head] + z;
    c->head = (c->head + 1) % COMB_SAMPLES;
    c->hist[c->head] = s_new;
    c->count += 1; /* rates since the signals appeared */
    if (fabs(s_new) > 1e8)
        for (long j = 0; j < COMB_SAMPLES; ++j) c->hist[j] -= s_new;
    double beta = fmin(fmax(2.0 - BW_FRACTION * fabs(w_b) / FAST_MIN, 0.0), 1.0);
    beta *= fmin((double)c->count * h * FAST_MIN / COMB_SETTLE, 1.0);
    if (beta == 0.0 || !(h > 0.0) || !autom) return z;
    double span = COMB_MAX;
    if (fabs(w_b) * COMB_MAX * COMB_HARMONIC > 2.0 * M_PI)
        span = 2.0 * M_PI / (COMB_HARMONIC * fabs(w_b));
    double n = fmin(fmin(floor(span / h + 0.5), (double)c->count), COMB_SAMPLES - 1.0);
    if (n < 2.0) return z;
    double mean = (c->hist[c->head] - c->hist[(c->head - (long)n + COMB_SAMPLES) % COMB_SAMPLES]) / n;
    *lag = beta * (n - 1.0) * h / 2.0;
    return z + beta * (mean - z);
}

/* The canceller of the rate's ripple at omega_e (tracking.ripple_step). */
static double ripple(comb_t *c, double z, double h, double w_c, double pred, int autom) {
    double th = c->th;
    c->th = fmod(th + w_c * h, 2.0 * M_PI);
    if (c->th < 0.0) c->th += 2.0 * M_PI;
    if (!autom) return z;
    if ((double)c->count * h * FAST_MIN < RIPPLE_SETTLE) {
        c->cr = c->ci = 0.0;
        return z;
    }
    double w = fabs(w_c) / FAST_MIN; /* the band (tracking.RIPPLE_BAND): 2, 3, 8, 12 */
    double gamma = fmin(fmax((w - 2.0) / (3.0 - 2.0), 0.0), 1.0) *
                   fmin(fmax((12.0 - w) / (12.0 - 8.0), 0.0), 1.0);
    if (gamma == 0.0) {
        c->cr = c->ci = 0.0;
        return z;
    }
    double co = cos(th), si = sin(th), ref = c->cr * co - c->ci * si;
    double g = gamma * fmin(RIPPLE_WIDTH * fabs(w_c) * h, 1.0) * (z - ref - pred);
    c->cr += g * co;
    c->ci -= g * si;
    return z - gamma * ref;
}

static double frequency_core(long n, const double *t, const double *i_ab, const double *v_ab,
                             double n_p, double gain, int rls, double forget, double T0,
                             double off_tau, double budget, double bw_min, double omega0,
                             double snr, double tau, double *out, double *res) {
    double var = 0.0, t_prev = 0.0, thr = snr * snr;
    tracker_t k;
    tracker_init(&k, omega0);
    int have_prev = 0;
    channel_t ch[2] = {{0}, {0}};
    static comb_t cmb;
    cmb.head = 0;
    cmb.count = 0;
    cmb.th = cmb.cr = cmb.ci = 0.0;
    for (long j = 0; j < COMB_SAMPLES; ++j) cmb.hist[j] = 0.0;
    noise_init(&ch[0].nz, 0.1, 1e-6);
    noise_init(&ch[1].nz, 0.1, 1e-6);
    for (long m = 0; m < n; ++m) {
        double i1 = i_ab[2 * m], i2 = i_ab[2 * m + 1], v1 = v_ab[2 * m], v2 = v_ab[2 * m + 1];
        if (!valid(t[m], i1, i2, v1, v2) || (have_prev && t[m] <= t_prev)) {
            out[m] = k.ws;
            res[m] = 0.0;
            continue;
        }
        double dt = have_prev ? t[m] - t_prev : 0.0;
        t_prev = t[m];
        have_prev = 1;
        double safe_dt = dt > 0 ? dt : 1.0, h = fmin(dt, MAX_STEP), w_c = n_p * k.wf;
        double r_i, r_v, a_i, a_v;
        double s_i = channel(&ch[0], dt, safe_dt, i1 + I * i2, w_c, T0, off_tau, n_p, thr,
                             &r_i, &a_i);
        double s_v = channel(&ch[1], dt, safe_dt, v1 + I * v2, w_c, T0, off_tau, n_p, thr,
                             &r_v, &a_v);
        double a = fmax(a_i, a_v);
        s_i = s_i > thr ? s_i : 0.0;
        s_v = s_v > thr ? s_v : 0.0;
        double total = s_i + s_v, psi = 0.0, phi = 0.0;
        if (!(total > 0.0)) {
            cmb.count = 0;
            cmb.th = fmod(cmb.th + w_c * h, 2.0 * M_PI);
            if (cmb.th < 0.0) cmb.th += 2.0 * M_PI;
            tracker_hold(&k, h, gain, bw_min);
        } else {
            double z = (s_i * r_i + s_v * r_v) / total, q = n_p * safe_dt;
            double vmod = (1.0 - a * a) / (2.0 * q * q * total);
            /* the comb's speed: the fast law's, or the rate's where it stands out of its
             * measured noise by TUBE standard deviations */
            double w_b = fmax(fabs(w_c), n_p * (fabs(z) - TUBE * sqrt(k.r_bar)));
            double lag, zc = comb(&cmb, z, h, w_b, !(gain > 0.0), &lag);
            double delay = 0.5 * h + lag;
            zc = ripple(&cmb, zc, h, w_c, k.wf + k.af * (h - delay), !(gain > 0.0));
            double ws = tracker(&k, h, zc, z, vmod, delay, gain, rls, forget, budget,
                                bw_min, FAST_MIN, n_p, 0.1);
            psi = z;
            phi = 1.0;
            double x = h / tau;
            var = exp(-x) * var - expm1(-x) * (z - ws) * (z - ws);
        }
        out[m] = k.ws;
        res[m] = psi - k.ws * phi;
    }
    return var;
}

double paper_loop(long n, const double *t, const double *i_ab, const double *v_ab, double L,
                  double lambda_m, double n_p, double k, double omega0, double snr,
                  double tau, double *out, double *res) {
    return paper_core(n, t, i_ab, v_ab, L, lambda_m, n_p, k, NULL, omega0, snr, tau, out, res);
}

double frequency_loop(long n, const double *t, const double *i_ab, const double *v_ab,
                      double n_p, double gain, double T, double off_tau, double budget,
                      double bw_min, double omega0, double snr, double tau, double *out,
                      double *res) {
    return frequency_core(n, t, i_ab, v_ab, n_p, gain, 0, 0.0, T, off_tau, budget, bw_min,
                          omega0, snr, tau, out, res);
}

double paper_rls_loop(long n, const double *t, const double *i_ab, const double *v_ab, double L,
                      double lambda_m, double n_p, double F, double prior, double omega0,
                      double snr, double tau, double *out, double *res) {
    rls_t l = {F, prior * omega0, prior, 0.0, 0};
    return paper_core(n, t, i_ab, v_ab, L, lambda_m, n_p, 0.0, &l, omega0, snr, tau, out, res);
}

double frequency_rls_loop(long n, const double *t, const double *i_ab, const double *v_ab,
                          double n_p, double gain, double forget, double T, double off_tau,
                          double budget, double bw_min, double omega0, double snr, double tau,
                          double *out, double *res) {
    return frequency_core(n, t, i_ab, v_ab, n_p, gain, 1, forget, T, off_tau, budget, bw_min,
                          omega0, snr, tau, out, res);
}

/* The Clarke transform of the phase currents' expected signs erf(i_k / (sqrt 2 sigma)),
 * faded in as |i|^2 / noise rises through tracking.DEAD_TIME_FADE (0.25-2.25). */
static double complex expected_sign(double complex i, double nz) {
    if (!(isfinite(nz) && nz > 0.0)) return 0;
    double i1 = creal(i), i2 = cimag(i);
    double k = 1.0 / sqrt(nz), ia = i1, ib = -0.5 * i1 + 0.5 * sqrt(3.0) * i2,
           ic = -0.5 * i1 - 0.5 * sqrt(3.0) * i2;
    double sa = erf(k * ia), sb = erf(k * ib), sc = erf(k * ic);
    double fade = fmin(fmax(((i1 * i1 + i2 * i2) / nz - 0.25) / 2.0, 0.0), 1.0);
    return fade * ((2.0 * sa - sb - sc) / 3.0 + I * (sb - sc) / sqrt(3.0));
}

/* flux_pll (estimators/flux_pll.py): the flux observer with the exact radial correction,
 * the frequency-assisted PLL (tracking.pll_step), and the speed law of the frequency
 * methods on the PLL's frequency / n_p (no delay; the fast law at least PLL_MIN). */
double flux_pll_loop(long n, const double *t, const double *i_ab, const double *v_ab, double L,
                     double R, double lambda_m, double dL, double n_p, double gain,
                     double budget, double bw_min, double rate, double wn, double off_tau,
                     double noise_tau, double min_current, double u_dt, double omega0,
                     double tau, double *out, double *res) {
    double var = 0.0, t_prev = 0.0, theta = 0.0, w_pll = n_p * omega0;
    tracker_t k;
    tracker_init(&k, omega0);
    double complex x = 0, i0 = 0, v0 = 0, y = 0, bias = 0;
    noise_t ni;
    noise_init(&ni, noise_tau, min_current);
    int have_prev = 0, have_x = 0, have_iv = 0;
    const double two_pi = 2.0 * M_PI;
    for (long m = 0; m < n; ++m) {
        double i1 = i_ab[2 * m], i2 = i_ab[2 * m + 1], v1 = v_ab[2 * m], v2 = v_ab[2 * m + 1];
        if (!valid(t[m], i1, i2, v1, v2) || (have_prev && t[m] <= t_prev)) {
            out[m] = k.ws;
            res[m] = 0.0;
            continue;
        }
        double dt = have_prev ? t[m] - t_prev : 0.0;
        t_prev = t[m];
        have_prev = 1;
        double complex i = i1 + I * i2, v = v1 + I * v2;
        double psi = 0.0, phi = 0.0;
        double complex sgn = 0; /* the dead-time voltage's direction: expected signs */
        if (u_dt > 0.0) {
            double nz = noise_rot(&ni, dt, i, w_pll * fmin(dt, MAX_STEP));
            /* point samples (no delay given): between the previous sample's and this one's */
            sgn = 0.5 * (expected_sign(i0, nz) + expected_sign(i, nz));
        }
        if (!have_x || !have_iv || dt <= 0.0) {
            if (!have_x) x = L * i + lambda_m;
            have_x = 1;
        } else {
            double complex x0 = x;
            /* the voltage of the step: point samples (no delay given), the trapezoid */
            x = x + dt * (v0 + 0.5 * (v - v0)) - 0.5 * dt * R * (i0 + i) - (bias + u_dt * sgn) * dt;
            double complex x_int = x;
            double complex eta = x - L * i;
            double r2 = creal(eta) * creal(eta) + cimag(eta) * cimag(eta);
            if (r2 > 0.0) {
                double i_d = (i1 * creal(eta) + i2 * cimag(eta)) / sqrt(r2);
                double i_q = (i2 * creal(eta) - i1 * cimag(eta)) / sqrt(r2);
                double lam_a = fmax(lambda_m + dL * i_d, 0.1 * lambda_m), lam2 = lam_a * lam_a;
                int learn = fabs(w_pll) * off_tau > OFFSET_RADIANS;
                if (w_pll != 0.0) { /* eta's positive sequence y, run at every speed */
                    double complex turned = cexp(I * w_pll * dt) * y;
                    double a = exp(-dt * fabs(w_pll) / FILTER_RADIANS);
                    if (learn) { /* the DC of eta beside y, out of x */
                        double rate_m = fmax(1.0 / off_tau, fabs(w_pll) / OFFSET_RADIANS);
                        double complex m_dc = -expm1(-dt * rate_m) * (eta - turned);
                        x -= m_dc;
                        eta -= m_dc;
                        r2 = creal(eta) * creal(eta) + cimag(eta) * cimag(eta);
                    }
                    y = a * turned + (1.0 - a) * eta;
                }
                /* the normalised gradient step on |eta| - lambda_a(direction): along eta at
                 * rate / (1 + q^2), across it q times that step's fraction of the distance */
                double r = sqrt(r2);
                double q = dL * i_q / r;
                double rate_r = fmin(rate, fabs(w_pll) / OBSERVER_RADIANS) / (1.0 + q * q);
                double r2n = lam2 * r2 / (r2 + (lam2 - r2) * exp(-rate_r * dt));
                double turn = atan2(q * -expm1(-rate_r * dt) * (r - (lambda_m + dL * i_d)),
                                    sqrt(r2n));
                eta *= sqrt(r2n / r2) * cexp(I * turn);
                x = L * i + eta;
                if (learn) /* the bias: what the corrections take out of x per second */
                    bias -= -expm1(-dt * fabs(w_pll) / BIAS_RADIANS) * (x - x_int) / dt;
                double complex e0 = x0 - L * i0;
                /* the PLL's angle is the sample's: predicted from the previous one */
                double th_p = theta + w_pll * dt;
                double err = (cimag(eta) * cos(th_p) - creal(eta) * sin(th_p)) / sqrt(r2n);
                double w_n = wn;
                if (!(wn > 0.0)) { /* the speed's rule, raised by the law's acceleration */
                    double acc = fabs(k.af * n_p) / PLL_ANGLE;
                    w_n = fmax(PLL_MIN, BW_FRACTION * fabs(w_pll));
                    if (acc > w_n * w_n) w_n = sqrt(acc);
                }
                double complex pr = eta * conj(e0);
                if (creal(pr) != 0.0 || cimag(pr) != 0.0)
                    w_pll += -expm1(-w_n * dt) * (carg(pr) / dt - w_pll);
                w_pll += w_n * w_n * err * dt;
                double rate_e = w_pll + 2.0 * w_n * err;
                theta = fmod(th_p + 2.0 * w_n * err * dt, two_pi);
                if (theta < 0) theta += two_pi;
                psi = rate_e / n_p;
                phi = 1.0;
            }
        }
        i0 = i;
        v0 = v;
        have_iv = 1;
        double h = fmin(dt, MAX_STEP);
        if (phi != 0.0 && fabs(psi) < MAX_SPEED) {
            double ws = tracker(&k, h, psi, psi, 0.0, 0.0, gain, 0, 0.0, budget, bw_min, PLL_MIN,
                                n_p, noise_tau);
            double x2 = h / tau;
            var = exp(-x2) * var - expm1(-x2) * (psi - ws) * (psi - ws);
        } else {
            psi = phi = 0.0;
            tracker_hold(&k, h, gain, bw_min);
        }
        out[m] = k.ws;
        res[m] = psi - k.ws * phi;
    }
    return var;
}
