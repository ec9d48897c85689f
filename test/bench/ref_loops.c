/* Compiled reference loops of the five estimators (the benchmarks' yardstick).
 * The same work as the estimators (test/reference_loops.py for paper and frequency):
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

static double frequency_core(long n, const double *t, const double *i_ab, const double *v_ab,
                             double n_p, double k, rls_t *l, double T, double omega0,
                             double snr, double tau, double *out, double *res) {
    double w = omega0, var = 0.0, t_prev = 0.0;
    double complex z_f[2] = {0, 0};
    int have_prev = 0;
    noise_t nz[2];
    noise_init(&nz[0], 0.1, 1e-6);
    noise_init(&nz[1], 0.1, 1e-6);
    for (long m = 0; m < n; ++m) {
        double i1 = i_ab[2 * m], i2 = i_ab[2 * m + 1], v1 = v_ab[2 * m], v2 = v_ab[2 * m + 1];
        if (!valid(t[m], i1, i2, v1, v2) || (have_prev && t[m] <= t_prev)) {
            out[m] = w;
            res[m] = 0.0;
            continue;
        }
        int fresh = !have_prev;
        double dt = fresh ? 0.0 : fmin(t[m] - t_prev, MAX_STEP);
        t_prev = t[m];
        have_prev = 1;
        double complex zs[2] = {i1 + I * i2, v1 + I * v2};
        double num = 0.0, den = 0.0;
        for (int c = 0; c < 2; ++c) {
            double n_raw = noise_step(&nz[c], dt, zs[c]);
            if (fresh) {
                z_f[c] = zs[c];
                continue;
            }
            double a = exp(-dt / T);
            double complex z_new = a * z_f[c] + (1.0 - a) * zs[c], prod = z_new * conj(z_f[c]);
            z_f[c] = z_new;
            double s_c = cabs(prod) / (n_raw * (1.0 - a) / (1.0 + a));
            double r2 = creal(zs[c]) * creal(zs[c]) + cimag(zs[c]) * cimag(zs[c]);
            if (r2 > snr * snr * n_raw && s_c > snr * snr) {
                num += s_c * carg(prod) / (n_p * dt);
                den += s_c;
            }
        }
        double psi = 0.0, phi = 0.0;
        if (den > 0 && fabs(num / den) < MAX_SPEED) {
            double x = dt / tau;
            psi = num / den;
            phi = 1.0;
            w = law(l, k, w, dt, psi, 1.0);
            var = exp(-x) * var - expm1(-x) * (psi - w) * (psi - w);
        }
        out[m] = w;
        res[m] = psi - w * phi;
    }
    return var;
}

double paper_loop(long n, const double *t, const double *i_ab, const double *v_ab, double L,
                  double lambda_m, double n_p, double k, double omega0, double snr,
                  double tau, double *out, double *res) {
    return paper_core(n, t, i_ab, v_ab, L, lambda_m, n_p, k, NULL, omega0, snr, tau, out, res);
}

double frequency_loop(long n, const double *t, const double *i_ab, const double *v_ab,
                      double n_p, double k, double T, double omega0, double snr, double tau,
                      double *out, double *res) {
    return frequency_core(n, t, i_ab, v_ab, n_p, k, NULL, T, omega0, snr, tau, out, res);
}

double paper_rls_loop(long n, const double *t, const double *i_ab, const double *v_ab, double L,
                      double lambda_m, double n_p, double F, double prior, double omega0,
                      double snr, double tau, double *out, double *res) {
    rls_t l = {F, prior * omega0, prior, 0.0, 0};
    return paper_core(n, t, i_ab, v_ab, L, lambda_m, n_p, 0.0, &l, omega0, snr, tau, out, res);
}

double frequency_rls_loop(long n, const double *t, const double *i_ab, const double *v_ab,
                          double n_p, double F, double prior, double T, double omega0,
                          double snr, double tau, double *out, double *res) {
    rls_t l = {F, prior * omega0, prior, 0.0, 0};
    return frequency_core(n, t, i_ab, v_ab, n_p, 0.0, &l, T, omega0, snr, tau, out, res);
}

/* flux_pll (estimators/flux_pll.py): the flux observer with the exact radial correction,
 * the PLL, and the normalised gradient law on psi = omega_pll / n_p, phi = 1. */
double flux_pll_loop(long n, const double *t, const double *i_ab, const double *v_ab, double L,
                     double R, double lambda_m, double dL, double n_p, double k, double rate,
                     double wn, double omega0, double tau, double *out, double *res) {
    double w = omega0, var = 0.0, t_prev = 0.0, theta = 0.0, w_pll = n_p * omega0;
    double complex x = 0, i0 = 0, v0 = 0;
    int have_prev = 0, have_x = 0, have_iv = 0;
    const double two_pi = 2.0 * M_PI;
    for (long m = 0; m < n; ++m) {
        double i1 = i_ab[2 * m], i2 = i_ab[2 * m + 1], v1 = v_ab[2 * m], v2 = v_ab[2 * m + 1];
        if (!valid(t[m], i1, i2, v1, v2) || (have_prev && t[m] <= t_prev)) {
            out[m] = w;
            res[m] = 0.0;
            continue;
        }
        double dt = have_prev ? t[m] - t_prev : 0.0;
        t_prev = t[m];
        have_prev = 1;
        double complex i = i1 + I * i2, v = v1 + I * v2;
        double psi = 0.0, phi = 0.0;
        if (!have_x || !have_iv || dt <= 0.0) {
            if (!have_x) x = L * i + lambda_m;
            have_x = 1;
        } else {
            x += 0.5 * dt * ((v0 - R * i0) + (v - R * i));
            double complex eta = x - L * i;
            double r2 = creal(eta) * creal(eta) + cimag(eta) * cimag(eta);
            if (r2 > 0.0) {
                double i_d = (i1 * creal(eta) + i2 * cimag(eta)) / sqrt(r2);
                double lam_a = fmax(lambda_m + dL * i_d, 0.1 * lambda_m), lam2 = lam_a * lam_a;
                double r2n = lam2 * r2 / (r2 + (lam2 - r2) * exp(-rate * dt));
                eta *= sqrt(r2n / r2);
                x = L * i + eta;
                double err = (cimag(eta) * cos(theta) - creal(eta) * sin(theta)) / sqrt(r2n);
                w_pll += wn * wn * err * dt;
                theta = fmod(theta + (w_pll + 2.0 * wn * err) * dt, two_pi);
                if (theta < 0) theta += two_pi;
                psi = w_pll / n_p;
                phi = 1.0;
            }
        }
        i0 = i;
        v0 = v;
        have_iv = 1;
        if (phi != 0.0 && fabs(psi) < MAX_SPEED) {
            double h = fmin(dt, MAX_STEP), x2 = h / tau, omd = -expm1(-k * h);
            w = (1.0 - omd) * w + omd * psi;
            var = exp(-x2) * var - expm1(-x2) * (psi - w) * (psi - w);
        }
        out[m] = w;
        res[m] = psi - w * phi;
    }
    return var;
}
