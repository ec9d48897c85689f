"""Baseline: nonlinear flux observer with a phase-locked loop (needs R).

The flux observer of Ortega et al., "Estimation of rotor position and speed of
permanent magnet synchronous motors with guaranteed stability" (IEEE TCST 2011):
with the stator flux x = L i + lambda_m [cos(theta_e), sin(theta_e)] and
eta = x_hat - L i,

    d x_hat/dt = v - R i + (gamma / 2) eta (lambda_m^2 - |eta|^2)

drives |eta| to lambda_m, so that eta points along the rotor magnet. A type-2
PLL locks on the angle of eta,

    e = sin(angle(eta) - theta_pll),  d omega_pll/dt = k_i e,
    d theta_pll/dt = omega_pll + k_p e,   k_p = 2 w_n, k_i = w_n^2,

and the PLL's frequency d theta_pll/dt = omega_pll + k_p e, over n_p, is the
mechanical speed (the integrator omega_pll alone would lag a ramp of
acceleration a by 2 a / w_n). The PLL is type 2 (no steady lag on a ramp) and
frequency-assisted (it acquires lock from any start); its natural frequency
w_n is ``pll_bandwidth``, or with 0 (the default) a quarter of the electrical speed
(at least 50 rad/s), so that it keeps lock through the fast transients of
small motors (:func:`sensorless_speed.tracking.pll_step`). With an explicit ``gain`` the PLL's
speed is smoothed by a first-order law of that bandwidth; without, it is the
output as it is.

Salient motors: with L = L_q, eta = x - L_q i is the active flux of Boldea,
Paicu and Andreescu ("Active flux concept for motion-sensorless unified AC
drives", IEEE Trans. Power Electron. 23(5), 2008): aligned with the rotor d
axis like the magnet flux, of magnitude lambda_a = lambda_m + (L_d - L_q) i_d.
The radial correction drives |eta| to that lambda_a, with i_d the current's
projection on eta's own direction. For L_d = L_q, lambda_a = lambda_m: the
observer of Ortega et al. as before. The voltage model needs no excitation
floor (the flux comes from integrating v - R i, which holds at zero current);
every sample after the first is used.

Discretisation per sample step: the voltage model v - R i by the trapezoidal
rule, then the radial correction by the exact solution of
d(r^2)/dt = gamma r^2 (lambda_m^2 - r^2) (a logistic law, stable for any step),
then the PLL by forward Euler. The observer is nonlinear and has no
linear-recurrence form: without numba it runs as a per-sample loop in plain
floats (about a microsecond per sample) on both paths; the compiled kernel
(:mod:`sensorless_speed.kernels`) runs the same step at C speed.
"""

from __future__ import annotations

import math

import numpy as np

from .. import kernels, tracking
from .base import SpeedEstimator


class FluxPLLEstimator(SpeedEstimator):
    """Ortega flux observer + PLL; psi = omega_pll / n_p, phi = 1."""

    method = "flux_pll"
    needs_voltage = True

    def _reset_regression(self) -> None:
        self._x: complex | None = None  # stator flux estimate
        self._prev: tuple[complex, complex] | None = None  # (i, v) of the last sample
        self._theta = 0.0
        self._w_pll = self.motor.n_p * self.omega_hat

    def diagnostics(self) -> dict[str, float]:
        """The PLL's natural frequency in use [rad/s]."""
        return {"bandwidth": tracking.pll_bandwidth(self.params.pll_bandwidth, self._w_pll)}

    def rotor_angle(self) -> float | None:
        """The PLL's angle: the active flux's, i.e. the rotor d axis (electrical, rad)."""
        return self._theta if self._x is not None else None

    def _pack(self, st) -> None:
        super()._pack(st)
        x, prev = self._x, self._prev
        st[kernels.FLUX_X : kernels.FLUX_X + 3] = (
            (0.0, 0.0, 0.0) if x is None else (x.real, x.imag, 1.0)
        )
        o = kernels.FLUX_PREV
        if prev is None:
            st[o : o + 5] = (0.0, 0.0, 0.0, 0.0, 0.0)
        else:
            st[o : o + 5] = (prev[0].real, prev[0].imag, prev[1].real, prev[1].imag, 1.0)
        st[kernels.THETA], st[kernels.W_PLL] = self._theta, self._w_pll

    def _unpack(self, st) -> None:
        super()._unpack(st)
        o = kernels.FLUX_X
        self._x = complex(float(st[o]), float(st[o + 1])) if st[o + 2] != 0.0 else None
        o = kernels.FLUX_PREV
        self._prev = (
            (complex(float(st[o]), float(st[o + 1])), complex(float(st[o + 2]), float(st[o + 3])))
            if st[o + 4] != 0.0
            else None
        )
        self._theta, self._w_pll = float(st[kernels.THETA]), float(st[kernels.W_PLL])

    def _regress(self, t, dt, i1, i2, v1, v2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # nonlinear: no array form; the array path runs the per-sample step
        n = t.shape[0]
        psi = np.zeros(n)
        phi = np.zeros(n)
        step = self._regress_step
        for k, (tk, h, a, b, c, d) in enumerate(
            zip(t.tolist(), dt.tolist(), i1.tolist(), i2.tolist(), v1.tolist(), v2.tolist())
        ):
            psi[k], phi[k], _ = step(tk, h, a, b, c, d)
        return psi, phi, phi != 0.0

    def _regress_step(self, t, dt, i1, i2, v1, v2) -> tuple[float, float, bool]:
        try:
            return self._observe(dt, i1, i2, v1, v2)
        except (ZeroDivisionError, OverflowError, ValueError):
            # degenerate input (a flux of zero or beyond float range): no estimate
            # from this sample; the observer starts again from the next one
            self._x = None
            self._prev = None
            return 0.0, 0.0, False

    def _observe(self, dt, i1, i2, v1, v2) -> tuple[float, float, bool]:
        m, p = self.motor, self.params
        L, R, lam = m.L, m.R, m.lambda_m
        i = complex(i1, i2)
        v = complex(v1, v2)
        x, prev = self._x, self._prev
        if x is None or prev is None or dt <= 0.0:
            if x is None:
                self._x = L * i + lam  # any start off L i converges
            self._prev = (i, v)
            return 0.0, 0.0, False
        i0, v0 = prev
        x0 = x
        x += 0.5 * dt * ((v0 - R * i0) + (v - R * i))
        eta = x - L * i
        r2 = eta.real * eta.real + eta.imag * eta.imag
        self._prev = (i, v)
        if not r2 > 0.0:
            self._x = x
            return 0.0, 0.0, False
        # active flux: lambda_a = lambda_m + (L_d - L_q) i_d (= lambda_m when L_d = L_q)
        i_d = (i.real * eta.real + i.imag * eta.imag) / math.sqrt(r2)
        lam_a = max(lam + (m.Ld - m.Lq) * i_d, 0.1 * lam)
        lam2 = lam_a * lam_a
        r2_new = lam2 * r2 / (r2 + (lam2 - r2) * math.exp(-p.observer_rate * dt))
        eta *= math.sqrt(r2_new / r2)
        self._x = L * i + eta
        e0 = x0 - L * i0
        rate, self._theta, self._w_pll = tracking.pll_step(
            self._theta,
            self._w_pll,
            eta.real,
            eta.imag,
            math.sqrt(r2_new),
            e0.real,
            e0.imag,
            dt,
            p.pll_bandwidth,
        )
        return rate / m.n_p, 1.0, True
