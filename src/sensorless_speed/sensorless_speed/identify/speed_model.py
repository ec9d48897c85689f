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
    onsets: np.ndarray | None = None,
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
    fitted with the parameters). A drive the suite does not know steps its
    load when it will, also while the speed still settles from a reference
    step: each of the ``onsets`` [s] (:func:`departures`, where the estimate
    starts to lag anew) inside a run and more than ``lead_s`` after its load
    step adds one more, D_k = max(0, t - t_k), a column each. Measured on the
    IPM under a speed controller of other bandwidths and inertia, reference
    and load steps at random times: a load step 0.3 s after a reference
    step, in one run, had put L_q 12 % low with the run's one step; 0.8 %
    low with its own. (Placing the steps where the rates fit the mechanics
    best was tried: the rates turn with the current's angle in every current
    step, which no rotor's mechanics explain, and the placed steps absorbed
    that on the IPM's ramps, lambda_m 1 % off and every inductance refused.)
    A run at the record's start or end is held at its one trusted end and
    gets the free slope instead. Two columns a run (and one a further
    departure), where hat functions would need one per pi of rotation: a wrong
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
    for lo, hi, left, right in _runs(bad):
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
        first = tt[0] + (lead_s if left else 0.0)
        later = [] if onsets is None else [o for o in onsets if first + lead_s < o < tt[-1]]
        ramps = [np.maximum(0.0, tt - ts) for ts in (first, *later)]
        if left and right:
            basis = [f - f[-1] * x for f in (q, *ramps)]
        elif right:
            basis = [f - f[-1] for f in (q, *ramps)]
        else:
            basis = [q, *ramps]
        for f in basis:
            size = float(np.max(np.abs(f)))
            if size > 0:
                col = np.zeros(n)
                col[k] = f / size
                cols.append(col)
    return w, (np.column_stack(cols) if cols else np.zeros((n, 0)))


def _runs(bad: np.ndarray):
    """(lo, hi, left, right) of each run of untrusted samples: its span with the trusted
    sample on either side (``left``/``right`` whether there is one), of 4 samples or more."""
    n = len(bad)
    edges = np.flatnonzero(np.diff(np.r_[0, bad.astype(int), 0]))
    for start, stop in zip(edges[::2], edges[1::2]):
        left, right = start > 0, stop < n
        lo = start - 1 if left else 0
        hi = stop if right else n - 1
        if hi - lo >= 3 and (left or right):
            yield lo, hi, left, right


def departures(
    t: np.ndarray, psi: np.ndarray, omega_hat: np.ndarray, bandwidth: float
) -> np.ndarray:
    """The times [s] at which a tracking estimate starts to lag a transient anew.

    An unsteady sample (:func:`steady_samples`) more than one time constant
    (1/``bandwidth``) after the previous one: a burst of them is one transient.
    """
    t = np.asarray(t, dtype=float)
    tb = t[_unsteady(psi, omega_hat)]
    if not len(tb):
        return tb
    return tb[np.r_[True, np.diff(tb) > 1.0 / max(bandwidth, 1e-9)]]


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


def _unsteady(psi: np.ndarray, omega_hat: np.ndarray) -> np.ndarray:
    """Samples whose rate departs from the estimate by more than 4 robust standard deviations."""
    gap = np.abs(np.asarray(psi) - np.asarray(omega_hat))
    noise = 1.4826 * float(np.median(gap))
    return gap > 4.0 * noise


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
    bad = _unsteady(psi, omega_hat)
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
