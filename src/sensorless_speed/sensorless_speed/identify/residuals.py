"""The residuals of (I2) and (I3) and their Jacobian: the chord geometry, the model's
flux at the windows' ends.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix

from .options import N_PAR
from .windows import _Windows


def _residuals(p: np.ndarray, win: _Windows, salient: bool) -> np.ndarray:
    """Residuals [V s]: (I2) per window, then the angle steps between neighbours (I3).

    p = (lambda_m, R, L_q, L_d, u_dt, speed correction coefficients...);
    L_d = L_q unless ``salient``.
    """
    return _model(p, win, salient, jacobian=False)[0]


@dataclass(frozen=True)
class _Geometry:
    """The chords of (I1) at parameters p and what follows from them, per window."""

    S: np.ndarray  # int s(i - offset) dt
    dS_a: np.ndarray | None  # its derivatives by the offset's alpha and beta parts
    dS_b: np.ndarray | None
    B: np.ndarray  # int (i - offset) dt
    chord: np.ndarray
    dtheta: np.ndarray  # rotation with the speed corrections
    half: np.ndarray  # sin(dtheta / 2)
    sgn: np.ndarray  # its sign (+1 at 0)
    size: np.ndarray  # |chord| (> 0)
    d: np.ndarray  # e^{j theta_mid} as if m_a = m_b: chord / (j sin(dtheta / 2)), normalised
    proj: np.ndarray  # mean i_d over the window
    IA: np.ndarray  # the motor's current at the window's ends, rotated to mid-window
    IB: np.ndarray
    i_da: np.ndarray  # i_d at the window's start and end (along d)
    i_db: np.ndarray


def _geometry(p: np.ndarray, win: _Windows, derivatives: bool = False) -> _Geometry:
    """Chords, rotations and mid-window directions at p (shared by the fit and its judges)."""
    _lam, R, Lq, _Ld, udt, oa, ob, _lam_rate, R_rate = p[:N_PAR]
    c = p[N_PAR:]
    offset = oa + 1j * ob
    dS_a = dS_b = None
    if offset != 0 or derivatives:
        S, dS_a, dS_b = win.sign_integrals(offset)
    else:
        S = win.S
    B = win.B - offset * win.T  # the motor's current is the measured one minus the offset
    chord = win.U - udt * S - R * B - Lq * win.C
    if R_rate:
        chord = chord - R_rate * (win.B1 - offset * win.T1)
    dtheta = win.dtheta + win.G @ c if len(c) else win.dtheta
    half = np.sin(0.5 * dtheta)
    sgn = np.where(half < 0, -1.0, 1.0)
    size = np.maximum(np.abs(chord), 1e-300)
    d = -1j * sgn * chord / size
    proj = (win.Q * np.conj(d)).real
    IA = win.IA - offset * win.RA
    IB = win.IB - offset * np.conj(win.RA)
    i_da = (IA * np.conj(d)).real
    i_db = (IB * np.conj(d)).real
    return _Geometry(S, dS_a, dS_b, B, chord, dtheta, half, sgn, size, d, proj, IA, IB, i_da, i_db)


def _model(
    p: np.ndarray, win: _Windows, salient: bool, jacobian: bool = True
) -> tuple[np.ndarray, np.ndarray | None]:
    """Residuals of (I2)-(I3) and, with ``jacobian``, their derivatives (rows x len(p)).

    With m_a != m_b (the flux's magnitude moves with i_d in a salient motor)
    the chord is, h = (theta_b - theta_a) / 2::

        c_ab = e^{j theta_mid} ((m_b - m_a) cos h + j (m_a + m_b) sin h)

    so |c_ab| = hypot(2 m sin h, Delta cos h) with m = (m_a + m_b) / 2,
    Delta = m_b - m_a, and the chord turns from j e^{j theta_mid} by
    -eps, eps = atan(Delta cos h / (2 m sin h)). i_d at the window's ends
    comes from the uncorrected direction (eps is small: second order).
    (The window's mean i_d in place of the ends' mean, and eps left out,
    cost the salient motor's L_q 2 % and L_d 3 % with the true speed.)
    """
    lam, R, Lq, Ld, udt = p[:5]
    lam_rate, R_rate = p[7], p[8]
    c = p[N_PAR:]
    n_corr = len(c)
    g = _geometry(p, win, derivatives=jacobian)
    chord, half, sgn, size = g.chord, g.half, g.sgn, g.size
    dL = (Ld - Lq) if salient else 0.0
    cos_h = np.cos(0.5 * g.dtheta)
    i_dm = 0.5 * (g.i_da + g.i_db)
    i_dd = g.i_db - g.i_da
    m = lam + dL * i_dm
    delta = dL * i_dd
    if lam_rate:
        # the flux at the window's ends drifts with the magnets' temperature
        m = m + lam_rate * 0.5 * (win.TA + win.TB)
        delta = delta + lam_rate * (win.TB - win.TA)
    A = 2.0 * m * half
    D = delta * cos_h
    M = np.maximum(np.hypot(A, D), 1e-300)
    eps = np.arctan2(sgn * D, sgn * A)
    d = g.d * np.exp(1j * eps)
    r_mag = size - M
    n = len(win.a)
    if n > 1:
        phi_mid = win.phi_mid + win.H @ c if n_corr else win.phi_mid
        step = d[1:] * np.conj(d[:-1]) * np.exp(-1j * np.diff(phi_mid))
        mean_size = 0.5 * (size[1:] + size[:-1])
        near = win.near[:-1]
        r = np.r_[r_mag, step.imag * near * mean_size]
    else:
        r = r_mag
    if not jacobian:
        return r, None
    # per parameter: the chord's size and angle, m and Delta; then M and eps
    d0c = np.conj(g.d)
    qa = (g.IA * d0c).imag  # d i_da / d (chord angle)
    qb = (g.IB * d0c).imag
    dchord = {
        1: -g.B,
        2: -win.C,
        4: -g.S,
        5: -udt * g.dS_a + R * win.T + R_rate * win.T1,
        6: -udt * g.dS_b + 1j * (R * win.T + R_rate * win.T1),
        8: -(win.B1 - (p[5] + 1j * p[6]) * win.T1),
    }
    zero = np.zeros(n)
    J = np.zeros((len(r), N_PAR))
    dang_all = {}
    for k in range(N_PAR):
        if k in dchord:
            v = dchord[k]
            dsize = (np.conj(chord) * v).real / size
            dalpha = (np.conj(chord) * v).imag / size**2
            da, db = qa * dalpha, qb * dalpha
            if k == 5:
                da = da - (win.RA * d0c).real
                db = db - (np.conj(win.RA) * d0c).real
            elif k == 6:
                da = da - (1j * win.RA * d0c).real
                db = db - (1j * np.conj(win.RA) * d0c).real
            dm = dL * 0.5 * (da + db)
            ddelta = dL * (db - da)
        else:
            dsize = dalpha = zero
            dm = ddelta = zero
        if k == 0:
            dm = dm + 1.0
        elif k == 2 and salient:
            dm, ddelta = dm - i_dm, ddelta - i_dd
        elif k == 3:
            if not salient:
                continue
            dm, ddelta = i_dm, i_dd
        elif k == 7:
            dm, ddelta = 0.5 * (win.TA + win.TB), win.TB - win.TA
        dA = 2.0 * half * dm
        dD = cos_h * ddelta
        J[:n, k] = dsize - (A * dA + D * dD) / M
        dang_all[k] = (dalpha + (A * dD - D * dA) / M**2, dsize)
    if n > 1:
        beta_cos = step.real * near
        beta_sin = step.imag * near
        rows = slice(n, len(r))
        for k, (dang, dsize) in dang_all.items():
            J[rows, k] = beta_cos * (dang[1:] - dang[:-1]) * mean_size + beta_sin * 0.5 * (
                dsize[1:] + dsize[:-1]
            )
    if not n_corr:
        return r, J
    # the corrections move the rotation (h = dtheta / 2) and the mid-window angle
    dA_th = m * cos_h
    dD_th = -0.5 * delta * half
    dM_th = (A * dA_th + D * dD_th) / M
    deps_th = (A * dD_th - D * dA_th) / M**2
    K = np.zeros((len(r), n_corr))
    K[:n] = win.G.multiply((-dM_th)[:, None]).toarray()
    if n > 1:
        Ge = csr_matrix(win.G.multiply(deps_th[:, None]))
        K[n:] = (
            ((win.H[1:] - win.H[:-1]) - (Ge[1:] - Ge[:-1]))
            .multiply((-beta_cos * mean_size)[:, None])
            .toarray()
        )
    return r, np.hstack([J, K])
