"""Linear regressions psi = omega phi used by the estimators.

Paper regression, equation (33), from instantaneous samples:

    a_i = |i|, a_v = |v|                                  (27)-(28)
    S   = i2 v1 - i1 v2,  sin(phi_i) = S / (a_i a_v)      (29)
    psi = a_v sin(phi_i) = S / a_i                        regressand
    phi = n_p (lambda_m sin(phi_i) - a_i L)               regressor

In steady state psi / phi = omega only if the voltage is aligned with the
back-EMF (the hidden assumption of step (30)); in general the ratio is
X / (n_p (lambda_m X / a_v + L a_i^2)) with X = i1 v2 - i2 v1
(:func:`paper_steady_state_estimate`).

Frequency regression, from the current filtered by (11), x_f = 1/(T p + 1) i:
the rotation rate of x_f is omega_e in steady state whatever R, L, lambda_m.
In continuous time psi_f = (x_f1 x_d2 - x_f2 x_d1) / n_p with x_d = p x_f and
phi_f = |x_f|^2. Sampled, x_f1 x_d2 - x_f2 x_d1 = |x_f|^2 d(angle x_f)/dt, and
the angle increment between successive filtered samples,
angle(z[k] conj(z[k-1])) with z = x_f1 + j x_f2, is exact for a rotating
vector at any sample rate (below Nyquist, |omega_e dt| < pi), where a finite
difference is not. So phi_f[k] = |z[k]| |z[k-1]| and
psi_f[k] = phi_f[k] angle(z[k] conj(z[k-1])) / (n_p dt[k]).
"""

from __future__ import annotations

import numpy as np

from .params import MotorParams
from .recurrence import linear_recurrence


def paper_regression(
    i1: np.ndarray, i2: np.ndarray, v1: np.ndarray, v2: np.ndarray, motor: MotorParams
) -> tuple[np.ndarray, np.ndarray]:
    """Regressand psi [V] and regressor phi [Wb] of (33) from current and voltage components.

    Samples with a_i = 0 or a_v = 0 carry no information; they get
    psi = phi = 0 (never NaN), which the gradient laws treat as no excitation.
    """
    with np.errstate(all="ignore"):
        a_i = np.sqrt(i1 * i1 + i2 * i2)
        a_v = np.sqrt(v1 * v1 + v2 * v2)
        S = i2 * v1
        S -= i1 * v2
        ok = a_i > 0
        ok &= a_v > 0
        if ok.all():
            psi = S / a_i
            phi = psi / a_v
        else:
            psi = np.divide(S, a_i, out=np.zeros_like(a_i), where=ok)
            phi = np.divide(psi, a_v, out=np.zeros_like(a_v), where=ok)
        # phi = n_p (lambda_m S / (a_i a_v) - a_i L), zero where a_i = 0
        phi *= motor.lambda_m
        a_i *= motor.L
        phi -= a_i
        phi *= motor.n_p
    return psi, phi


def paper_steady_state_estimate(
    i_ab: np.ndarray, v_ab: np.ndarray, motor: MotorParams
) -> np.ndarray:
    """Where (34) settles for given samples [rad/s, mechanical].

    omega_hat = X / (n_p (lambda_m X / a_v + L a_i^2)), X = i1 v2 - i2 v1,
    i.e. psi / phi written without the intermediate angles. Equal to the true
    speed only when v is aligned with the back-EMF.
    """
    X = i_ab[:, 0] * v_ab[:, 1] - i_ab[:, 1] * v_ab[:, 0]
    a_i2 = np.sum(i_ab**2, axis=1)
    a_v = np.hypot(v_ab[:, 0], v_ab[:, 1])
    return X / (motor.n_p * (motor.lambda_m * X / a_v + motor.L * a_i2))


def lowpass(t_step: np.ndarray, x: np.ndarray, T: float, x0: complex | float) -> np.ndarray:
    """Filter (11), 1/(T p + 1), over samples with steps dt (irregular allowed).

    Exact for an input held between samples: x_f[k] = a x_f[k-1] + (1 - a) x[k]
    with a = exp(-dt[k] / T).
    """
    a = np.exp(-t_step / T)
    return linear_recurrence(a, (1.0 - a) * x, x0)


def frequency_regression(
    z: np.ndarray, z_prev: complex, dt: np.ndarray, motor: MotorParams
) -> tuple[np.ndarray, np.ndarray]:
    """psi_f [A^2 rad/s] and phi_f [A^2] from filtered current samples z (complex).

    ``z_prev`` is the filtered sample before z[0]; ``dt`` the steps [s] (> 0).
    """
    zp = np.empty_like(z)
    zp[0] = z_prev
    zp[1:] = z[:-1]
    w = z * np.conj(zp)
    phi = np.abs(w)
    psi = phi * np.angle(w) / (motor.n_p * dt)
    return psi, phi
