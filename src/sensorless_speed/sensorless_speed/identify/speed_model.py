"""The speed the windows need, in steady states (the parameter-free estimate where it is
steady: :func:`steady_samples`) and in transients (the rotor's mechanics: :func:`speed_basis`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.sparse import csr_matrix

from .options import PARAMETERS
from .windows import _Windows, current_noise, sign_vector


def speed_basis(
    t: np.ndarray,
    i_ab: np.ndarray,
    v_ab: np.ndarray,
    omega_e: np.ndarray,
    trusted: np.ndarray,
    lead_s: float = 0.0,
    R: float = 0.0,
    u_dt: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """The speed where it is not trusted: a base and the columns of its correction.

    In each run of untrusted samples the rotor obeys its mechanics,
    J d omega/dt = T_e - T_L, with the torque T_e = k_t i_tau, i_tau = |i|
    sign(i_p): the current's magnitude (the torque's measure under i_d = 0
    and, to first order in the saliency, under MTPA) with the sign of the
    active current i_p = Re(i conj(u)) / |u| (motoring or braking), and a
    load that may step once, when the transient starts (``lead_s`` [s] after
    the run's first sample: how long before its first unsteady sample a run
    begins). Integrated, with the trusted speed at the run's ends w_lo, w_hi::

        omega(t) = w_lo + (w_hi - w_lo) x + c_1 (Q(t) - Q_hi x) + c_2 (D(t) - D_hi x)

    with x = (t - t_lo) / (t_hi - t_lo), Q = int i_tau dt and D = max(0, t - t_s)
    from the run's start: exact for a rigid rotor with a constant k_t / J
    and one load step at t_s, whatever k_t, J and the loads (c_1, c_2 are
    fitted with the parameters). A run at the record's start or end is held
    at its one trusted end and gets the free slope instead. Two columns a
    run, where hat functions would need one per pi of rotation: a wrong
    L_q's current-step signature cannot be mimicked by the rotor's torque.

    Returns (base speed [rad/s], columns (n, m), each scaled to at most 1
    [rad/s per unit coefficient], zero outside its run).
    """
    t = np.asarray(t, dtype=float)
    omega_e0 = np.asarray(omega_e, dtype=float)
    w = omega_e0.copy()
    n = len(t)
    bad = ~np.asarray(trusted, bool)
    if not bad.any():
        return w, np.zeros((n, 0))
    i = i_ab[:, 0] + 1j * i_ab[:, 1]
    u = v_ab[:, 0] + 1j * v_ab[:, 1]
    if R or u_dt:
        # the air gap's power: the losses (once fitted) out of the terminals'
        u = u - R * i - u_dt * sign_vector(i_ab, current_noise(i_ab))
    # the active current alone (tried) follows the load angle as well: L_q 0.4 % lower
    torque = np.abs(i) * np.sign((i * np.conj(u)).real)
    cols = []
    edges = np.flatnonzero(np.diff(np.r_[0, bad.astype(int), 0]))
    for start, stop in zip(edges[::2], edges[1::2]):
        left, right = start > 0, stop < n
        lo = start - 1 if left else 0
        hi = stop if right else n - 1
        if hi - lo < 3 or not (left or right):
            continue
        k = slice(lo, hi + 1)
        tt = t[k]
        x = (tt - tt[0]) / (tt[-1] - tt[0])
        if left and right:
            w[k] = w[lo] + (w[hi] - w[lo]) * x
        else:  # the record's start or end: held at its trusted end
            w[k] = w[hi] if right else w[lo]
        # the power's sign is the torque's times the speed's; in a run that
        # reverses, the estimate's sign is known better than the line's (the
        # IPM's ramp through zero: the fitted speed's error 42 -> 3 rad/s rms);
        # elsewhere the run's own sign (the estimate's wavers at a start-up)
        reverses = left and right and w[lo] * w[hi] < 0.0
        tk = torque[k] * np.where((omega_e0[k] if reverses else w[k]) < 0.0, -1.0, 1.0)
        q = np.r_[0.0, np.cumsum(0.5 * (tk[1:] + tk[:-1]) * np.diff(tt))]
        ramp = np.maximum(0.0, tt - (tt[0] + (lead_s if left else 0.0)))
        if left and right:
            basis = [q - q[-1] * x, ramp - ramp[-1] * x]
        elif right:
            basis = [q - q[-1], ramp - ramp[-1]]
        else:
            basis = [q, ramp]
        for f in basis:
            size = float(np.max(np.abs(f)))
            if size > 0:
                col = np.zeros(n)
                col[k] = f / size
                cols.append(col)
    return w, (np.column_stack(cols) if cols else np.zeros((n, 0)))


def with_speed_basis(win: _Windows, t: np.ndarray, basis: np.ndarray) -> _Windows:
    """The windows with the sensitivities of their rotation to the speed corrections."""
    if basis.shape[1] == 0:
        return win
    dt = np.diff(np.asarray(t, dtype=float))[:, None]
    P = np.vstack(
        [np.zeros((1, basis.shape[1])), np.cumsum(0.5 * (basis[1:] + basis[:-1]) * dt, axis=0)]
    )
    return replace(
        win, G=csr_matrix(P[win.b] - P[win.a]), H=csr_matrix(0.5 * (P[win.a] + P[win.b]))
    )


def steady_samples(
    t: np.ndarray, psi: np.ndarray, omega_hat: np.ndarray, bandwidth: float
) -> np.ndarray:
    """Where a tracking estimate can be trusted: its inputs agreed with it for a while.

    A sample is unsteady when the instantaneous rate ``psi`` departs from the
    estimate by more than 4 robust standard deviations (a transient the
    estimate lags); trusted are the samples more than 8 time constants
    (1/``bandwidth``) after the last unsteady one and more than one before
    the next.
    """
    t = np.asarray(t, dtype=float)
    gap = np.abs(np.asarray(psi) - np.asarray(omega_hat))
    noise = 1.4826 * float(np.median(gap))
    bad = gap > 4.0 * noise
    last = np.maximum.accumulate(np.where(bad, t, -np.inf))
    nxt = np.minimum.accumulate(np.where(bad, t, np.inf)[::-1])[::-1]
    tau = 1.0 / max(bandwidth, 1e-9)
    return ((t - last) > 8.0 * tau) & ((nxt - t) > tau)


def _start(win: _Windows, hold: dict[str, float]) -> np.ndarray:
    """A first guess: lambda_m from the chords alone, the inductance a third of lambda_m / |i|max.

    (At L_q = 0 the residuals of a steady state do not move with L_q to first
    order, so the fit must not start there; the fit then chooses among guesses.)
    """
    lam = float(np.median(np.abs(win.U) / np.maximum(2 * np.abs(np.sin(0.5 * win.dtheta)), 1e-9)))
    lam = hold.get("lambda_m", lam)
    i_max = max(float(np.max(win.current)), 1e-12)
    L = hold.get("L_q", lam / i_max / 3.0)
    rest = (hold.get(n, 0.0) for n in PARAMETERS[4:])
    return np.array([lam, hold.get("R", 0.0), L, hold.get("L_d", L), *rest])
