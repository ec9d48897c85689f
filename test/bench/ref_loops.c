/* Compiled reference loops of the two estimators (the benchmarks' yardstick).
 * Same arithmetic as test/reference_loops.py; built by bench_core.py with cc -O2. */
#include <complex.h>
#include <math.h>

void paper_loop(long n, const double *t, const double *i_ab, const double *v_ab, double L,
                double lambda_m, double n_p, double k, double omega0, double min_exc,
                double *out) {
    double w = omega0, t_prev = t[0];
    for (long m = 0; m < n; ++m) {
        double i1 = i_ab[2 * m], i2 = i_ab[2 * m + 1], v1 = v_ab[2 * m], v2 = v_ab[2 * m + 1];
        double a_i = hypot(i1, i2), a_v = hypot(v1, v2), dt = t[m] - t_prev;
        t_prev = t[m];
        if (a_i > 0 && a_v > 0) {
            double S = i2 * v1 - i1 * v2, psi = S / a_i;
            double phi = n_p * (lambda_m * S / (a_i * a_v) - a_i * L);
            if (fabs(phi) > min_exc) {
                double d = exp(-k * phi * phi * dt);
                w = d * w + (1.0 - d) * psi / phi;
            }
        }
        out[m] = w;
    }
}

void frequency_loop(long n, const double *t, const double *i_ab, double n_p, double k, double T,
                    double omega0, double min_exc, double *out) {
    double w = omega0;
    double complex z_f = i_ab[0] + I * i_ab[1];
    out[0] = w;
    for (long m = 1; m < n; ++m) {
        double dt = t[m] - t[m - 1], a = exp(-dt / T);
        double complex z = i_ab[2 * m] + I * i_ab[2 * m + 1];
        double complex z_new = a * z_f + (1.0 - a) * z, prod = z_new * conj(z_f);
        double phi = cabs(prod), psi = phi * carg(prod) / (n_p * dt);
        z_f = z_new;
        if (phi > min_exc) {
            double g = k * phi * phi / (phi * phi + min_exc * min_exc), d = exp(-g * dt);
            w = d * w + (1.0 - d) * psi / phi;
        }
        out[m] = w;
    }
}
