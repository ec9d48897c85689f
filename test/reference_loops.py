"""Per-sample reference implementations in plain floats and the math module.

Independent of the package's vectorised code, and doing the same work: input
checks (finite, |x| < 1e12, increasing stamps), the regression, the
exact-step gradient law, the running variance and the residual. The unit
tests compare the array API against them; the benchmarks use them as the
baseline of "a per-sample Python loop of the same method".
"""

from __future__ import annotations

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


class _Noise:
    """Per-sample noise power: bias-corrected geometric mean of |second difference|^2 / 6,
    times e^gamma, unknown (inf) before 32 second differences."""

    def __init__(self, tau, floor):
        self.tau, self.floor2 = tau, floor * floor
        self.x1 = self.x2 = None
        self.s = self.w = 0.0
        self.count = 0

    def step(self, dt, x):
        out = math.inf
        if self.x2 is not None:
            d2 = x - 2.0 * self.x1 + self.x2
            e = max((d2.real * d2.real + d2.imag * d2.imag) / 6.0, self.floor2)
            c = 1.0 - math.exp(-max(dt, 0.0) / self.tau)
            self.s = (1.0 - c) * self.s + c * math.log(e)
            self.w = (1.0 - c) * self.w + c
            self.count += 1
            if self.count >= 32:
                out = max(math.exp(self.s / self.w) * math.exp(0.5772156649015329), self.floor2)
        self.x2, self.x1 = self.x1, x
        return out


def paper_loop(
    t, i_ab, v_ab, L, lambda_m, n_p, k, omega0=0.0, tau=1.0, snr=3.0, noise_tau=0.1, floor=1e-6
):
    """Regression (33), law (34); returns (omega_hat list, final variance, residuals, rejected)."""
    out, res = [], []
    w, var, t_prev, rejected = omega0, 0.0, None, 0
    n_i, n_v = _Noise(noise_tau, floor), _Noise(noise_tau, floor)
    for tk, (i1, i2), (v1, v2) in zip(t, i_ab, v_ab):
        if not _valid(tk, i1, i2, v1, v2) or (t_prev is not None and tk <= t_prev):
            rejected += 1
            out.append(w)
            res.append(0.0)
            continue
        dt = 0.0 if t_prev is None else min(tk - t_prev, MAX_STEP)
        t_prev = tk
        noise_i = n_i.step(dt, complex(i1, i2))
        noise_v = n_v.step(dt, complex(v1, v2))
        a_i = math.sqrt(i1 * i1 + i2 * i2)
        a_v = math.sqrt(v1 * v1 + v2 * v2)
        psi = phi = 0.0
        if a_i > 0 and a_v > 0:
            psi = (i2 * v1 - i1 * v2) / a_i
            phi = n_p * (lambda_m * (psi / a_v) - L * a_i)
        above = a_i * a_i > snr * snr * noise_i and a_v * a_v > snr * snr * noise_v
        if above and phi != 0 and abs(psi / phi) < MAX_SPEED:
            target = psi / phi
            omd = -math.expm1(-k * phi * phi * dt)
            w = (1.0 - omd) * w + omd * target
            x = dt / tau
            var = math.exp(-x) * var - math.expm1(-x) * (target - w) ** 2
        out.append(w)
        res.append(psi - w * phi)
    return out, var, res, rejected
