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

The frequency methods' rates (the regression psi = omega, phi = 1 of
rotation rates) are computed per sample in :mod:`sensorless_speed.tracking`.
"""

from __future__ import annotations

import numpy as np

from .params import MotorParams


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
