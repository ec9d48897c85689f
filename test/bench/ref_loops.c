/* Compiled reference loops of the two estimators (the benchmarks' yardstick).
 * The same work as test/reference_loops.py: input checks, regression, exact-step
 * gradient law, running variance, residual. Built by bench_core.py with cc -O2. */
#include <complex.h>
#include <math.h>

#define MAX_INPUT 1e12
#define MAX_SPEED 1e9
#define MAX_STEP 1e6

static int valid(double t, double a, double b, double c, double d) {
    return isfinite(t) && fabs(a) < MAX_INPUT && fabs(b) < MAX_INPUT && fabs(c) < MAX_INPUT &&
           fabs(d) < MAX_INPUT;
}

double paper_loop(long n, const double *t, const double *i_ab, const double *v_ab, double L,
                  double lambda_m, double n_p, double k, double omega0, double min_exc,
                  double tau, double *out, double *res) {
    double w = omega0, var = 0.0, t_prev = 0.0;
    int have_prev = 0;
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
        double a_i = sqrt(i1 * i1 + i2 * i2), a_v = sqrt(v1 * v1 + v2 * v2), psi = 0, phi = 0;
        if (a_i > 0 && a_v > 0) {
            psi = (i2 * v1 - i1 * v2) / a_i;
            phi = n_p * (lambda_m * (psi / a_v) - L * a_i);
        }
        if (fabs(phi) > min_exc && fabs(psi / phi) < MAX_SPEED) {
            double target = psi / phi, omd = -expm1(-k * phi * phi * dt), x = dt / tau;
            w = (1.0 - omd) * w + omd * target;
            var = exp(-x) * var - expm1(-x) * (target - w) * (target - w);
        }
        out[m] = w;
        res[m] = psi - w * phi;
    }
    return var;
}

double frequency_loop(long n, const double *t, const double *i_ab, const double *v_ab,
                      double n_p, double k, double T, double omega0, double min_exc, double tau,
                      double *out, double *res) {
    double w = omega0, var = 0.0, t_prev = 0.0;
    double complex z_f = 0;
    int have_prev = 0;
    for (long m = 0; m < n; ++m) {
        double i1 = i_ab[2 * m], i2 = i_ab[2 * m + 1];
        if (!valid(t[m], i1, i2, v_ab[2 * m], v_ab[2 * m + 1]) || (have_prev && t[m] <= t_prev)) {
            out[m] = w;
            res[m] = 0.0;
            continue;
        }
        double complex z = i1 + I * i2;
        if (!have_prev) {
            z_f = z;
            t_prev = t[m];
            have_prev = 1;
            out[m] = w;
            res[m] = 0.0;
            continue;
        }
        double dt = fmin(t[m] - t_prev, MAX_STEP), a = exp(-dt / T);
        t_prev = t[m];
        double complex z_new = a * z_f + (1.0 - a) * z, prod = z_new * conj(z_f);
        double phi = cabs(prod), psi = phi * carg(prod) / (n_p * dt);
        z_f = z_new;
        if (phi > min_exc && fabs(psi / phi) < MAX_SPEED) {
            double target = psi / phi, x = dt / tau;
            double omd = -expm1(-k * phi * phi / (phi * phi + min_exc * min_exc) * dt);
            w = (1.0 - omd) * w + omd * target;
            var = exp(-x) * var - expm1(-x) * (target - w) * (target - w);
        }
        out[m] = w;
        res[m] = psi - w * phi;
    }
    return var;
}
