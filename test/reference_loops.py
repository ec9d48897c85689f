"""Per-sample reference implementations in plain floats and the math module.

Independent of the package's vectorised code: the unit tests compare the
array API against them, and the benchmarks use them as the baseline.
"""

from __future__ import annotations

import cmath
import math


def paper_loop(t, i_ab, v_ab, L, lambda_m, n_p, k, omega0=0.0, min_exc=1e-9):
    """Regression (33) and the exact-step gradient law (34), one sample at a time."""
    out = []
    w = omega0
    t_prev = None
    for tk, (i1, i2), (v1, v2) in zip(t, i_ab, v_ab):
        a_i = math.hypot(i1, i2)
        a_v = math.hypot(v1, v2)
        dt = 0.0 if t_prev is None else tk - t_prev
        t_prev = tk
        if a_i > 0 and a_v > 0:
            S = i2 * v1 - i1 * v2
            psi = S / a_i
            phi = n_p * (lambda_m * S / (a_i * a_v) - a_i * L)
            if abs(phi) > min_exc:
                decay = math.exp(-k * phi * phi * dt)
                w = decay * w + (1.0 - decay) * psi / phi
        out.append(w)
    return out


def frequency_loop(t, i_ab, n_p, k, T, omega0=0.0, min_exc=1e-9):
    """Filter (11), phase increment of the filtered current, normalised law."""
    out = []
    w = omega0
    z_f = None
    t_prev = None
    for tk, (i1, i2) in zip(t, i_ab):
        z = complex(i1, i2)
        if z_f is None:
            z_f = z
            t_prev = tk
            out.append(w)
            continue
        dt = tk - t_prev
        t_prev = tk
        a = math.exp(-dt / T)
        z_new = a * z_f + (1.0 - a) * z
        prod = z_new * z_f.conjugate()
        phi = abs(prod)
        psi = phi * cmath.phase(prod) / (n_p * dt)
        z_f = z_new
        if phi > min_exc:
            g = k * phi * phi / (phi * phi + min_exc * min_exc)
            decay = math.exp(-g * dt)
            w = decay * w + (1.0 - decay) * psi / phi
        out.append(w)
    return out
