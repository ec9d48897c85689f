"""Per-sample reference implementations in plain floats and the math module.

Independent of the package's vectorised code, and doing the same work: input
checks (finite, |x| < 1e12, increasing stamps), the regression, the
exact-step gradient law, the running variance and the residual. The unit
tests compare the array API against them; the benchmarks use them as the
baseline of "a per-sample Python loop of the same method".
"""

from __future__ import annotations

import cmath
import math

MAX_INPUT = 1e12
MAX_SPEED = 1e9
MAX_STEP = 1e6


def _valid(t, i1, i2, v1, v2):
    return (
        math.isfinite(t)
        and abs(i1) < MAX_INPUT
        and abs(i2) < MAX_INPUT
        and abs(v1) < MAX_INPUT
        and abs(v2) < MAX_INPUT
    )


def paper_loop(t, i_ab, v_ab, L, lambda_m, n_p, k, omega0=0.0, min_exc=1e-9, tau=1.0):
    """Regression (33), law (34); returns (omega_hat list, final variance, residuals, rejected)."""
    out, res = [], []
    w, var, t_prev, rejected = omega0, 0.0, None, 0
    for tk, (i1, i2), (v1, v2) in zip(t, i_ab, v_ab):
        if not _valid(tk, i1, i2, v1, v2) or (t_prev is not None and tk <= t_prev):
            rejected += 1
            out.append(w)
            res.append(0.0)
            continue
        dt = 0.0 if t_prev is None else min(tk - t_prev, MAX_STEP)
        t_prev = tk
        a_i = math.sqrt(i1 * i1 + i2 * i2)
        a_v = math.sqrt(v1 * v1 + v2 * v2)
        psi = phi = 0.0
        if a_i > 0 and a_v > 0:
            psi = (i2 * v1 - i1 * v2) / a_i
            phi = n_p * (lambda_m * (psi / a_v) - L * a_i)
        if abs(phi) > min_exc and abs(psi / phi) < MAX_SPEED:
            target = psi / phi
            omd = -math.expm1(-k * phi * phi * dt)
            w = (1.0 - omd) * w + omd * target
            x = dt / tau
            var = math.exp(-x) * var - math.expm1(-x) * (target - w) ** 2
        out.append(w)
        res.append(psi - w * phi)
    return out, var, res, rejected


def frequency_loop(t, i_ab, v_ab, n_p, k, T, omega0=0.0, min_exc=1e-9, tau=1.0):
    """Filter (11), phase increment of the filtered current, normalised law; as paper_loop."""
    out, res = [], []
    w, var, t_prev, z_f, rejected = omega0, 0.0, None, None, 0
    for tk, (i1, i2), (v1, v2) in zip(t, i_ab, v_ab):
        if not _valid(tk, i1, i2, v1, v2) or (t_prev is not None and tk <= t_prev):
            rejected += 1
            out.append(w)
            res.append(0.0)
            continue
        z = complex(i1, i2)
        if z_f is None:
            z_f, t_prev = z, tk
            out.append(w)
            res.append(0.0)
            continue
        dt = min(tk - t_prev, MAX_STEP)
        t_prev = tk
        a = math.exp(-dt / T)
        z_new = a * z_f + (1.0 - a) * z
        prod = z_new * z_f.conjugate()
        phi = abs(prod)
        psi = phi * cmath.phase(prod) / (n_p * dt)
        z_f = z_new
        if phi > min_exc and abs(psi / phi) < MAX_SPEED:
            target = psi / phi
            omd = -math.expm1(-k * phi * phi / (phi * phi + min_exc * min_exc) * dt)
            w = (1.0 - omd) * w + omd * target
            x = dt / tau
            var = math.exp(-x) * var - math.expm1(-x) * (target - w) ** 2
        out.append(w)
        res.append(psi - w * phi)
    return out, var, res, rejected
