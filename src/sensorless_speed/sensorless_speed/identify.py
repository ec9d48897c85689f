"""Motor parameters (R, L_q, L_d, lambda_m) from a recording of normal operation.

No encoder and no test sequence: the speed comes from the suite's
parameter-free estimate (``frequency``, which needs only n_p) or from a
recorded truth; the rotor angle is eliminated.

The equations
-------------
The stator voltage equation of the PMSM (the paper's (4)-(6) with L_d, L_q,
:class:`~sensorless_speed.params.MotorParams`) in the stator frame, written
for the *active flux* psi_a = psi_s - L_q i (Boldea et al., "Active flux
concept for motion-sensorless unified AC drives", IEEE Trans. Power Electron.
23(5), 2008)::

    u - R i - L_q di/dt = d/dt (m e^{j theta}),      m = lambda_m + (L_d - L_q) i_d

integrated over a window [t_a, t_b] of the recording::

    c_ab := int u dt - u_dt int s(i) dt - R int i dt - L_q (i_b - i_a)
          = m_b e^{j theta_b} - m_a e^{j theta_a}                          (I1)

``s(i)`` is the Clarke transform of the phase currents' signs and u_dt the
dead-time voltage (each phase loses dead_time/T_s of u_dc against its
current's sign), a nuisance parameter that would otherwise be read as
resistance. The left side is linear in the parameters; the right side needs
the rotor angle only through theta_b - theta_a = 2 h = int omega_e dt,
since with m = (m_a + m_b)/2 and Delta = m_b - m_a::

    c_ab = e^{j theta_mid} (Delta cos h + 2 j m sin h)
    |c_ab| = hypot(2 m sin h, Delta cos h)                                  (I2)

exactly, in transients as in steady state, for any rotor angle. The chord's
direction gives the angle at the window's middle (c_ab / (j sin h) is along
e^{j theta_mid}, turned by eps = atan(Delta cos h / (2 m sin h))), hence
i_d at the window's ends, so that m_a, m_b = lambda_m + (L_d - L_q) i_d
separate L_d from L_q whenever i_d moves (MTPA under a load change).
(m_a = m_b, the window's mean i_d and eps = 0 were the model before: with
the true speed the IPM's L_q came out 2.9 % low and L_d 3.4 %, now 1.3 %
and 0.5 %.)

The windows span a fixed electrical rotation (``rotation``, default pi/2) so
that the chord is large against the noise at every speed; one window starts
every half window. The residuals of (I2) over all windows are minimised by
scipy.optimize.least_squares over (lambda_m, R, L_q, L_d, u_dt), with the
angle steps between overlapping neighbours as further residuals (I3: their
chords' directions differ by the rotation between their middles, which a
wrong L_q breaks in every current transient).

The speed. With a recorded truth it is taken as it is. Without, it is the
parameter-free ``frequency`` estimate, exact in a steady state (0.01 % here)
but lagging in a transient, where a window's speed error would be a
proportional lambda_m error. So the estimate is trusted only where it is
steady (:func:`steady_samples`), and in each transient the speed follows
the rotor's mechanics (:func:`speed_basis`): a line between the trusted
speeds at the transient's ends plus two fitted terms, the integral of the
current's magnitude signed by the power flow (the torque over the inertia,
k_t / J unknown) and a load
step at the transient's start, both zero at the ends. Two coefficients a
transient, fitted jointly with the parameters: a rotor's torque cannot mimic
the chord direction jumps that a wrong L_q makes in every current step (I3),
and the transients identify L_q, R and u_dt (their currents differ from
the steady ones). The transients' fit starts twice: with the corrections at
zero (the line), and at the estimate with the torque's sign from the air
gap's power (the steady windows' R and u_dt taken out of the terminals'
power, which near zero speed the losses outweigh); the lower residual goes
on. Once the transients are accepted, the windows are placed anew by the
fitted speed and fitted again (:func:`_identify_windows`).
Measured on the IPM recording (seed 0): the estimate is 14.5 rad/s
(electrical, rms) off the truth in the transients, the fitted speed
0.29 rad/s. (Hat functions, one per pi of rotation, were the model before:
their freedom took the L_q signature, L_q 13 % low and L_d refused, against
2.6 % and 2.3 % low now.) The steady windows are fitted
first; when the joint fit moves lambda_m from their value by more than 3
standard errors and 0.5 %, the transients are left out (their speed was not
found), and with them the inductances (steady states alone show L_d i_d,
not L_q: :func:`_identify_windows`). An inductance first guess of
lambda_m / (3 |i|max) avoids L_q = 0, where the residuals of a steady state
are flat in L_q.

Current sensor offsets delta. A drive regulates the *measured* current, so
the motor carries -delta at DC: the voltage holds -R delta, and the phase
currents' zero crossings (hence s(i)) move. With delta the chord is
int u dt - u_dt int s(i - delta) dt - R (int i dt - delta T) - L_q (i_b - i_a);
delta is fitted (s with the expected signs, erf of the current over its noise,
so that it has a derivative) when a fit on the trusted windows finds it beyond
3 standard errors, else held at 0. It is started from a fit without the
dead-time term, where it enters only as R delta.

Standard errors are delete-one-block jackknife estimates over ``blocks``
contiguous parts of the recording: they carry the noise and also how much the
operating points disagree (model error, a biased speed in a transient),
which an error from the residuals alone would not. To them adds the spread
of the fits over four placements of the window chain (``PLACEMENTS``): a
parameter that only the model's small errors determine moves with the
placement, which the jackknife keeps. A parameter whose
standard error exceeds ``max_relative_error`` of its value stays in the fit
(so that it biases nothing else) but is refused: not reported, not written.
L_d is separated only when i_d spreads over more than 3 % of the largest
current (1 to 99 % of the windows); otherwise the model is non-salient.

Assumptions and their cost
--------------------------
- ``u`` is the voltage the inverter applied, averaged over each period (the
  reference of a drive without saturation); the dead-time part is fitted.
  A saturated or distorted inverter voltage biases R first.
- The speed: a steady estimate's noise averages out over a window; a bias
  of the estimate in a steady state biases lambda_m by the same fraction.
- i is the current at the period's start; int i dt is the trapezoid of the
  samples (a PWM drive samples at the carrier peak, where the ripple is zero).
- i_d at the window's ends from the chord's direction: eps and the ends'
  rotation from mid-window are small, their errors second order.
- A parameter that the recording does not determine (R with almost no
  current, L_d with i_d at 0, lambda_m with no speed) is named with the
  operation that would identify it and left out, never guessed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import csr_matrix
from scipy.special import erf

from .frames import clarke, inverse_clarke

#: The fitted quantities: written to the params file (u_dt as
#: estimator.dead_time_voltage, where it is determined).
PARAMETERS = ("lambda_m", "R", "L_q", "L_d", "u_dt", "offset_alpha", "offset_beta")
#: How many there are (the speed corrections follow them in a parameter vector).
N_PAR = len(PARAMETERS)
#: Units of the printed values.
UNITS = {
    "lambda_m": "Wb",
    "R": "ohm",
    "L_q": "H",
    "L_d": "H",
    "u_dt": "V",
    "offset_alpha": "A",
    "offset_beta": "A",
}


class IdentificationError(ValueError):
    """The recording identifies nothing (one line, for the CLI's exit 2)."""


@dataclass(frozen=True)
class IdentifyOptions:
    """Settings of :func:`identify`.

    Attributes
    ----------
    rotation : float
        Electrical rotation a window spans [rad] (I2).
    max_window_s : float
        Longest window [s]: at lower speeds the window spans less rotation,
        and one that spans less than ``min_rotation`` is not used.
    min_rotation : float
        Smallest electrical rotation of a usable window [rad].
    blocks : int
        Contiguous parts of the recording for the jackknife standard errors.
    max_relative_error : float
        A parameter whose standard error exceeds this fraction of its value is
        not identified.
    dead_time : bool
        Fit the dead-time voltage u_dt (else it is held at 0).
    delay : int
        Periods between a voltage's stamp and the period it is applied in: 0
        (the suite's convention: motor_sim stamps the voltage of the period
        that starts at the current's sample) or 1 (a drive that logs the
        reference it will apply next period). It cannot be told from the
        data in steady state, where it looks like an inductance.
    """

    rotation: float = math.pi / 2
    max_window_s: float = 0.05
    min_rotation: float = 0.2
    blocks: int = 10
    max_relative_error: float = 0.2
    dead_time: bool = True
    delay: int = 0


@dataclass
class Identification:
    """What :func:`identify` found.

    ``values`` holds every parameter that was identified or held (lambda_m,
    R, L_q, L_d, u_dt; u_dt is not a motor parameter and is not written),
    ``std_errors`` the standard errors of the identified ones, ``held`` the
    names held at a given value, ``refused`` the parameters not identified
    with the one-line reason, ``points`` for each identified parameter the
    operating points that determined it.
    """

    values: dict[str, float]
    std_errors: dict[str, float]
    held: dict[str, float]
    refused: dict[str, str]
    points: dict[str, str]
    windows: int
    delay: int
    rms_residual: float
    salient: bool
    notes: list[str] = field(default_factory=list)

    def dead_time_voltage(self, max_relative_error: float = 0.2) -> float | None:
        """The inverter's dead-time voltage u_dt [V] where it is determined (standard
        error within ``max_relative_error`` of a positive value), else None: what
        ``estimator.dead_time_voltage`` takes (flux_pll's compensation)."""
        u, se = self.values.get("u_dt", 0.0), self.std_errors.get("u_dt")
        if se is None or not u > 0.0 or se > max_relative_error * u:
            return None
        return u

    def motor_section(self, n_p: int, scaling: str | None = None) -> dict[str, float | int | str]:
        """The ``motor`` mapping of a params file: R, L or L_d/L_q, lambda_m, n_p."""
        out: dict[str, float | int | str] = {}
        v = self.values
        known = set(self.std_errors) | set(self.held)
        if "lambda_m" in known:
            out["lambda_m"] = v["lambda_m"]
        if "R" in known:
            out["R"] = v["R"]
        if "L_q" in known:
            if self.salient and "L_d" in known:
                out["L_d"] = v["L_d"]
                out["L_q"] = v["L_q"]
            else:
                out["L"] = v["L_q"]
        out["n_p"] = int(n_p)
        if scaling:
            out["scaling"] = scaling
        return out


@dataclass(frozen=True)
class _Windows:
    """The window sums of (I1), the rotation and the current's mean rotated to mid-window."""

    a: np.ndarray  # start index
    b: np.ndarray  # end index
    U: np.ndarray  # int u dt [V s] (complex)
    S: np.ndarray  # int s(i) dt [s] (complex)
    B: np.ndarray  # int i dt [A s] (complex)
    C: np.ndarray  # i_b - i_a [A] (complex)
    dtheta: np.ndarray  # electrical rotation [rad]
    Q: np.ndarray  # mean current rotated to the middle of the window [A] (complex)
    IA: np.ndarray  # current at the start, rotated to mid-window: i_a e^{j dtheta/2} [A]
    IB: np.ndarray  # current at the end, rotated to mid-window: i_b e^{-j dtheta/2} [A]
    RA: np.ndarray  # e^{j dtheta/2} (to take an offset out of IA; IB's is its conjugate)
    t_mid: np.ndarray  # [s]
    speed: np.ndarray  # mean electrical speed [rad/s]
    current: np.ndarray  # mean |i| [A]
    phi_mid: np.ndarray  # electrical angle from the speed at mid-window [rad]
    near: np.ndarray  # 1 where the next window overlaps this one, else 0
    G: np.ndarray  # (windows, columns): d dtheta / d (speed correction coefficient) [s]
    H: np.ndarray  # (windows, columns): d phi_mid / d (speed correction coefficient) [s]
    T: np.ndarray  # duration [s]
    periods: _Periods  # the samples, to recompute S for a current offset (not per window)
    #: the speed the windows were placed by and its correction columns, (n,) and
    #: (n, m) over the samples (not per window); None: placed by a speed as it is
    placement: tuple[np.ndarray, np.ndarray] | None = None

    def take(self, keep: np.ndarray) -> _Windows:
        keep = np.flatnonzero(keep)
        whole = ("periods", "placement")
        parts = {
            f: getattr(self, f) if f in whole else getattr(self, f)[keep]
            for f in self.__dataclass_fields__
        }
        out = _Windows(**parts)
        return replace(out, near=_near(out.a, out.b))

    def sign_integrals(self, offset: complex) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """S and its derivatives by the offset's alpha and beta parts, for the currents
        minus ``offset`` (the expected signs, erf, so that the derivatives exist)."""
        per = self.periods
        cached = per.signs.get("last")
        if cached is not None and cached[0] == offset:
            # the fit asks for the residuals and the Jacobian at the same offset
            return tuple(P[self.b] - P[self.a] for P in cached[1])
        i0 = per.i0 - offset
        sig = max(per.sigma, 1e-12)
        phases = inverse_clarke(i0.real, i0.imag)
        signs = [erf(x / (math.sqrt(2.0) * sig)) for x in phases]
        slope = [math.sqrt(2.0 / math.pi) / sig * np.exp(-0.5 * (x / sig) ** 2) for x in phases]
        al, be, _ = clarke(*signs)
        # d phase / d offset_alpha = -(1, -1/2, -1/2); / d offset_beta = -(0, sqrt3/2, -sqrt3/2)
        h = 0.5 * math.sqrt(3.0)
        da = clarke(-slope[0], 0.5 * slope[1], 0.5 * slope[2])
        db = clarke(0.0 * slope[0], -h * slope[1], h * slope[2])
        prefixes = tuple(
            _prefix((x + 1j * y) * per.dt) for x, y in ((al, be), (da[0], da[1]), (db[0], db[1]))
        )
        per.signs["last"] = (offset, prefixes)
        return tuple(P[self.b] - P[self.a] for P in prefixes)


@dataclass(frozen=True)
class _Periods:
    """Per period: the current at its start (complex) and its length; the current noise."""

    i0: np.ndarray
    dt: np.ndarray
    sigma: float
    #: the sign integrals' prefix sums at the last offset asked for (every window
    #: set of the record shares them: fits, jackknife, placements)
    signs: dict = field(default_factory=dict, compare=False, repr=False)


def _near(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """1.0 where a window overlaps the next one (their angle step is checked), else 0."""
    return np.r_[(a[1:] < b[:-1]).astype(float), 0.0]


def sign_vector(i_ab: np.ndarray, sigma: float = 0.0) -> np.ndarray:
    """Clarke transform of the phase currents' signs (complex; |s| is 4/3 or 2/sqrt 3).

    With a noise standard deviation ``sigma`` [A], the expected sign of the
    true current given the measured one, erf(i / (sqrt 2 sigma)) per phase.
    """
    phases = inverse_clarke(i_ab[:, 0], i_ab[:, 1])
    if sigma > 0:
        signs = [erf(x / (math.sqrt(2.0) * sigma)) for x in phases]
    else:
        signs = [np.sign(x) for x in phases]
    al, be, _ = clarke(*signs)
    return al + 1j * be


def current_noise(i_ab: np.ndarray) -> float:
    """Standard deviation of the current's sample-to-sample noise [A] (robust).

    From the third differences (a smooth signal's vanish, white noise's have
    variance 20 sigma^2), the median absolute value over both components.
    """
    d3 = np.diff(np.asarray(i_ab, dtype=float), n=3, axis=0)
    if len(d3) == 0:
        return 0.0
    return float(1.4826 * np.median(np.abs(d3)) / np.sqrt(20.0))


def _prefix(x: np.ndarray) -> np.ndarray:
    out = np.zeros(len(x) + 1, dtype=x.dtype)
    np.cumsum(x, out=out[1:])
    return out


def make_windows(
    t: np.ndarray,
    i_ab: np.ndarray,
    v_ab: np.ndarray,
    omega_e: np.ndarray,
    options: IdentifyOptions = IdentifyOptions(),
    delay: int = 0,
    phase: float = 0.0,
) -> _Windows:
    """The windows of (I1)-(I2) over a record (vectorised: prefix sums).

    ``delay`` = 1 pairs the current's period k with the voltage stamped k - 1.
    ``phase`` (0..1) starts the chain of windows that fraction of a half
    window later: another placement over the same samples.
    """
    t = np.asarray(t, dtype=float)
    i = i_ab[:, 0] + 1j * i_ab[:, 1]
    u = v_ab[:, 0] + 1j * v_ab[:, 1]
    if delay:
        u = np.r_[u[:delay], u[:-delay]]
    dt = np.diff(t)
    w = np.asarray(omega_e, dtype=float)
    # per period k (t_k .. t_k+1): voltage, trapezoid current, sign vector
    i_mean = 0.5 * (i[:-1] + i[1:])
    # the inverter switches by the current at the period start; its sign is
    # known only so well as the noise allows
    sigma = current_noise(i_ab)
    s = sign_vector(i_ab[:-1], sigma)
    phi = np.r_[0.0, np.cumsum(0.5 * (w[:-1] + w[1:]) * dt)]  # electrical angle [rad]
    arc = np.r_[0.0, np.cumsum(np.abs(0.5 * (w[:-1] + w[1:])) * dt)]
    PU, PS, PB = _prefix(u[:-1] * dt), _prefix(s * dt), _prefix(i_mean * dt)
    n = len(t)
    starts = np.arange(n - 1)
    ends = np.searchsorted(arc, arc[starts] + options.rotation)
    longest = np.searchsorted(t, t[starts] + options.max_window_s, side="right") - 1
    ends = np.minimum(np.minimum(ends, longest), n - 1)
    ok = (ends > starts + 1) & (arc[ends] - arc[starts] >= options.min_rotation)
    # a new window every half window: near-independent residuals
    sel = []
    k = 0
    starts_ok = np.flatnonzero(ok)
    if phase > 0.0 and len(starts_ok):
        first = starts_ok[0]
        k = np.searchsorted(starts_ok, first + int(phase * max(1, (ends[first] - first) // 2)))
    while k < len(starts_ok):
        a = starts_ok[k]
        sel.append(a)
        nxt = a + max(1, (ends[a] - a) // 2)
        k = np.searchsorted(starts_ok, nxt)
    a = np.asarray(sel, dtype=int)
    b = ends[a]
    PA = _prefix(np.abs(i_mean) * dt)
    dur = t[b] - t[a]
    mid_phi = 0.5 * (phi[a] + phi[b])
    # mean current over the window, rotated to the window's middle
    rot = i * np.exp(-1j * phi)
    PR = _prefix(0.5 * (rot[:-1] + rot[1:]) * dt)
    Q = (PR[b] - PR[a]) / dur * np.exp(1j * mid_phi)
    half_turn = np.exp(0.5j * (phi[b] - phi[a]))
    return _Windows(
        a=a,
        b=b,
        U=PU[b] - PU[a],
        S=PS[b] - PS[a],
        B=PB[b] - PB[a],
        C=i[b] - i[a],
        dtheta=phi[b] - phi[a],
        Q=Q,
        IA=i[a] * half_turn,
        IB=i[b] * np.conj(half_turn),
        RA=half_turn,
        t_mid=0.5 * (t[a] + t[b]),
        speed=(phi[b] - phi[a]) / dur,
        current=(PA[b] - PA[a]) / dur,
        phi_mid=mid_phi,
        near=_near(a, b),
        G=np.zeros((len(a), 0)),
        H=np.zeros((len(a), 0)),
        T=dur,
        periods=_Periods(i0=i[:-1], dt=dt, sigma=sigma),
    )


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
    _lam, R, Lq, _Ld, udt, oa, ob = p[:N_PAR]
    c = p[N_PAR:]
    offset = oa + 1j * ob
    dS_a = dS_b = None
    if offset != 0 or derivatives:
        S, dS_a, dS_b = win.sign_integrals(offset)
    else:
        S = win.S
    B = win.B - offset * win.T  # the motor's current is the measured one minus the offset
    chord = win.U - udt * S - R * B - Lq * win.C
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
        5: -udt * g.dS_a + R * win.T,
        6: -udt * g.dS_b + 1j * R * win.T,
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


def _fit(
    win: _Windows,
    start: np.ndarray,
    free: np.ndarray,
    salient: bool,
    max_nfev: int = 100,
) -> tuple[np.ndarray, np.ndarray]:
    # (Levenberg-Marquardt converges in tens of steps here; beyond 100 it crawls
    # along a direction the record does not determine, which the refusals catch.)
    """Least squares over the free parameters and the speed corrections (analytic Jacobian).

    ``start`` holds the 5 parameters (and, optionally, the corrections);
    returns (parameters and corrections, Jacobian of the free parameters).
    """
    n_corr = win.G.shape[1]
    p = np.zeros(N_PAR + n_corr)
    p[: min(len(start), len(p))] = start[: len(p)]
    mask = np.r_[free, np.ones(n_corr, bool)]
    if not mask.any():
        return p, np.zeros((len(win.a), 0))

    def full(x: np.ndarray) -> np.ndarray:
        q = p.copy()
        q[mask] = x
        return q

    def fun(x: np.ndarray) -> np.ndarray:
        return _model(full(x), win, salient, jacobian=False)[0]

    cols = np.flatnonzero(mask)

    def jac(x: np.ndarray):
        return _model(full(x), win, salient)[1][:, cols]

    typical = np.array([max(abs(p[0]), 1e-6), 1.0, 1e-3, 1e-3, 1.0, 0.1, 0.1])
    scale = np.r_[typical[free], np.ones(n_corr)]
    res = least_squares(fun, p[mask], jac=jac, x_scale=scale, method="lm", max_nfev=max_nfev)
    p[mask] = res.x
    return p, res.jac[:, : int(free.sum())]


def identify(
    t: np.ndarray,
    i_ab: np.ndarray,
    v_ab: np.ndarray,
    omega_e: np.ndarray,
    hold: dict[str, float] | None = None,
    options: IdentifyOptions = IdentifyOptions(),
    trusted: np.ndarray | None = None,
    delay: int | None = None,
    lead_s: float = 0.0,
) -> Identification:
    """Identify lambda_m, R, L_q, L_d (and the dead-time voltage) from a record, given a speed.

    Parameters
    ----------
    t : ndarray (n,)
        Sample times [s], increasing.
    i_ab, v_ab : ndarray (n, 2)
        Stator current [A] and voltage [V] (alpha, beta); v_ab[k] is the
        voltage over the period from t_k, or from t_k+1 (``delay`` = 1; None
        takes ``options.delay``).
    omega_e : ndarray (n,)
        Electrical speed [rad/s] (n_p times the mechanical estimate or truth).
    hold : dict
        Parameters held at a known value (``lambda_m``, ``R``, ``L_q``,
        ``L_d``; ``L`` holds both inductances).
    trusted : ndarray (n,) of bool
        Samples where the speed is trusted; a window is used when its first
        and last sample are. None trusts every sample. Elsewhere the speed
        follows the rotor's mechanics, fitted (:func:`speed_basis`).
    lead_s : float
        How long a run of untrusted samples starts before its transient [s]
        (where a load step would be; :func:`speed_basis`).

    Raises
    ------
    IdentificationError
        When the record identifies nothing (no rotation, no usable samples).
    """
    hold = _holdings(hold)
    t, i_ab, v_ab, omega_e, trusted = _usable(t, i_ab, v_ab, omega_e, trusted)
    if delay is None:
        delay = options.delay
    base, basis = speed_basis(t, i_ab, v_ab, omega_e, trusted, lead_s)

    def place(speed: np.ndarray, columns: np.ndarray) -> list[_Windows]:
        return [
            _trusted_windows(t, i_ab, v_ab, speed, columns, options, delay, f) for f in PLACEMENTS
        ]

    def reposition(win: _Windows, c: np.ndarray | None, p: np.ndarray) -> list[_Windows]:
        # the torque from the motor's current (the measured one less the fitted
        # offsets) and the air gap's power (the fitted losses out); the
        # columns matched to the speed ``win`` fitted (c None: to the estimate)
        speed, columns = win.placement
        fitted = omega_e if c is None else speed + columns @ c
        shift = np.array([p[5], p[6]])
        columns = speed_basis(t, i_ab - shift, v_ab, omega_e, trusted, lead_s, p[1], p[4])[1]
        runs = ~trusted
        c = np.linalg.lstsq(columns[runs], (fitted - base)[runs], rcond=None)[0]
        return place(base + columns @ c, columns)

    win, *others = place(base, basis)
    try:
        result = _identify_windows(win, hold, options, others, reposition=reposition)
    except IdentificationError:
        # the speed corrections may take what the steady windows alone determine
        if not win.G.shape[1]:
            raise
        plain = _steady_part(win)
        if len(plain.a) < 2 * len(PARAMETERS):
            raise
        others = [_steady_part(w) for w in others]
        result = _identify_windows(plain, hold, options, others, steady_only=True)
        result.notes.append(
            "transients: left out (with the speed fitted there, lambda_m was not determined)"
        )
    if not trusted.any():
        # no trusted end to hold a transient to: the speed was taken as it is
        result.notes.append(
            "speed: never steady in this recording; taken as it is (a lagging estimate "
            "biases lambda_m: record a steady part, or use --use-truth)"
        )
    result.delay = delay
    return result


def _holdings(hold: dict[str, float] | None) -> dict[str, float]:
    """Held values with ``L`` spelled out as L_d = L_q = L."""
    hold = {k: float(v) for k, v in (hold or {}).items()}
    if "L" in hold:
        L = hold.pop("L")
        hold.setdefault("L_q", L)
        hold.setdefault("L_d", L)
    unknown = set(hold) - set(PARAMETERS)
    if unknown:
        raise ValueError(f"cannot hold {sorted(unknown)}: known are {', '.join(PARAMETERS)}, L")
    return hold


def _usable(t, i_ab, v_ab, omega_e, trusted):
    """The finite samples (as arrays), the others dropped."""
    t = np.asarray(t, dtype=float)
    i_ab = np.asarray(i_ab, dtype=float)
    v_ab = np.asarray(v_ab, dtype=float)
    omega_e = np.asarray(omega_e, dtype=float)
    trusted = np.ones(len(t), bool) if trusted is None else np.asarray(trusted, bool)
    good = np.isfinite(t) & np.isfinite(i_ab).all(axis=1) & np.isfinite(v_ab).all(axis=1)
    good &= np.isfinite(omega_e)
    if good.sum() < 3:
        raise IdentificationError("nothing to identify: fewer than 3 finite samples")
    return t[good], i_ab[good], v_ab[good], omega_e[good], trusted[good]


def _trusted_windows(t, i_ab, v_ab, omega_e, basis, options, delay, phase) -> _Windows:
    """The windows over the speed ``omega_e``, with the speed corrections of ``basis``."""
    win = make_windows(t, i_ab, v_ab, omega_e, options, delay, phase)
    if len(win.a) < 2 * len(PARAMETERS):
        top = float(np.max(np.abs(omega_e))) if len(omega_e) else 0.0
        raise IdentificationError(
            f"nothing to identify: {len(win.a)} windows with rotation (electrical speed at "
            f"most {top:.3g} rad/s; a window of at most {options.max_window_s * 1e3:g} ms "
            f"needs {options.min_rotation:g} rad): record the motor running"
        )
    return replace(with_speed_basis(win, t, basis), placement=(omega_e, basis))


def _rms(p: np.ndarray, win: _Windows, salient: bool) -> float:
    return float(np.sqrt(np.mean(_residuals(p, win, salient) ** 2)))


#: A current that never exceeds this [A] (nor 10 noise deviations) carries no parameter.
NO_CURRENT_A = 1e-6
#: Function evaluations of a jackknife refit (it starts at the whole record's solution).
JACKKNIFE_STEPS = 20
#: Placements of the window chain (fractions of a half window): the first is the
#: fit, the others are refitted to measure how much the result depends on where
#: the windows fall (:func:`_identify_windows`).
PLACEMENTS = (0.0, 0.25, 0.5, 0.75)
#: How closely the transients (their speed fitted) must agree with the steady windows on lambda_m.
LAMBDA_AGREEMENT = 0.005
#: Spread of i_d (1..99 %) against the largest current below which L_d is not
#: identified. Measured (seed 0): the non-salient robot motor under i_d = 0 spreads
#: 1.2-1.4 % (fitted as salient it would report L_d 27 % off with se 11 %); the
#: IPM's ramps under a constant load 4.4 % (L_d then within 2 %; non-salient, its
#: L_q was 7 % and R 5 % off with the true speed).
D_CURRENT_SPREAD = 0.03


def _d_spread(p: np.ndarray, win: _Windows) -> float:
    """How far i_d (at the fitted rotor angle) spreads over the windows, 1 to 99 % [A]."""
    lo, hi = np.percentile(_geometry(p, win).proj, [1, 99])
    return float(hi - lo)


def _d_current_moves(p: np.ndarray, win: _Windows) -> bool:
    """Whether i_d spreads enough to tell L_d from L_q (3 % of the largest current)."""
    return _d_spread(p, win) > D_CURRENT_SPREAD * float(np.percentile(np.abs(win.Q), 99))


def _significant_offsets(
    win: _Windows, hold: dict[str, float], options: IdentifyOptions
) -> tuple[float, float] | None:
    """The current sensors' offsets when the record shows them, else None (held at 0).

    Fitted on the windows whose speed is trusted; shown means beyond 3 jackknife
    standard errors and beyond the current's noise in alpha or beta (free offsets
    on a clean record only add freedom that the dead-time and resistance terms
    then share).
    """
    plain = _steady_part(win)
    if len(plain.a) < 2 * len(PARAMETERS):
        return None
    p = _raw_fit(plain, hold, options, _start(plain, hold))
    free = np.array([n not in hold for n in PARAMETERS])
    free[3] &= bool(p[3] != p[2])
    free[4] &= options.dead_time
    if not (free[5] and free[6]):
        return None
    se = np.full(N_PAR, np.inf)
    se[free] = _jackknife(plain, p, free, bool(free[3]), options.blocks)
    # shown: beyond 3 standard errors, and above the current's noise (a smaller
    # offset moves no zero crossing that the noise does not move already)
    noise = plain.periods.sigma
    if any(abs(p[k]) > max(3.0 * se[k], noise) for k in (5, 6)):
        return float(p[5]), float(p[6])
    return None


def _steady_part(win: _Windows) -> _Windows:
    """The windows that no speed correction moves (their speed trusted), without the corrections."""
    if not win.G.shape[1]:
        return win
    return _plain(win.take(np.asarray(abs(win.G).sum(axis=1)).ravel() == 0))


def _same(win: _Windows) -> _Windows:
    return win


def _plain(win: _Windows) -> _Windows:
    """The windows without speed corrections (their speed taken as it is)."""
    empty = np.zeros((len(win.a), 0))
    return replace(win, G=empty, H=empty)


def _raw_fit(
    win: _Windows, hold: dict[str, float], options: IdentifyOptions, start: np.ndarray
) -> np.ndarray:
    """Every parameter fitted (none judged): salient, or with L_d = L_q when that fits as well.

    The best of three inductance guesses; a salient fit whose L_d is
    implausible (outside 0.2..5 L_q) is replaced by the non-salient one.
    """
    free = np.array([n not in hold for n in PARAMETERS])
    free[4] &= options.dead_time
    best = None
    for scale in (0.3, 1.0, 3.0) if free[2] else (1.0,):
        guess = start.copy()
        guess[2] *= scale
        if free[3]:
            guess[3] = guess[2]
        if free[4]:
            # the offsets first with no dead-time term (then they enter only as R times
            # themselves, a smooth problem), so that the sign integrals start near them
            first = free.copy()
            first[4] = False
            guess, _ = _fit(win, guess, first, True)
        p, _ = _fit(win, guess, free, True)
        rms = _rms(p, win, True)
        if best is None or rms < best[0]:
            best = (rms, p)
    p = best[1]
    if not (0.2 * p[2] < p[3] < 5.0 * p[2]) and "L_d" not in hold:
        q = start.copy()
        free[3] = False
        p, _ = _fit(win, q, free, False)
        p[3] = p[2]
    return p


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


def _jackknife(
    win: _Windows, p: np.ndarray, free: np.ndarray, salient: bool, blocks: int
) -> np.ndarray:
    """Delete-one-block jackknife standard errors of the free parameters."""
    edges = np.linspace(win.t_mid[0], win.t_mid[-1], blocks + 1)
    part = np.clip(np.searchsorted(edges, win.t_mid, side="right") - 1, 0, blocks - 1)
    est = []
    for g in range(blocks):
        keep = part != g
        if keep.sum() < free.sum() + 2:
            continue
        # warm-started from the whole fit: a few steps suffice
        q, _ = _fit(win.take(keep), p, free, salient, max_nfev=JACKKNIFE_STEPS)
        est.append(q[:N_PAR][free])
    est = np.array(est)
    g = len(est)
    if g < 2:
        return np.full(int(free.sum()), np.inf)
    return np.sqrt((g - 1) / g * ((est - est.mean(axis=0)) ** 2).sum(axis=0))


def _reason(
    name: str,
    value: float = math.nan,
    se: float = math.nan,
    spread: float = 0.0,
    steady: bool = False,
) -> str:
    """Why ``name`` is not identified, and what would identify it (one line)."""
    if steady and name in ("L_q", "L_d"):
        return (
            f"{'L' if name == 'L_q' else name}: not identified from steady states alone (the "
            "transients, where the current's steps show it, were left out: their speed was "
            "not found); --use-truth with a recorded speed, or a recording with load steps "
            "at steady speed, identifies it"
        )
    fit = f" ({value:.3g} +- {se:.2g})" if math.isfinite(se) else ""
    if name == "R":
        return (
            f"R: not determined to 20 %{fit}: the resistive drop was not told from the "
            "inverter's dead-time voltage and the noise; a recording with two or more load "
            "levels identifies it"
        )
    if name == "L_q":
        return (
            f"L: not determined to 20 %{fit}: the current changed too little against the "
            "back-EMF; a load step or a speed step under load identifies it"
        )
    if name == "L_d":
        if not math.isfinite(se):
            return (
                f"L_d: not identified: i_d stayed near 0 (it spread over {spread:.2g} A); "
                "a recording with a d-axis current (MTPA under load, field weakening) separates "
                "L_d from L_q; L is L_q"
            )
        return (
            f"L_d: not determined to 20 %{fit}: i_d spread over {spread:.2g} A only; more "
            "load (MTPA) or field weakening separates L_d from L_q; L is L_q"
        )
    return "lambda_m: the voltage did not determine it: record the motor running at speed"


def _points(win: _Windows, jac_col: np.ndarray) -> str:
    """Where the sensitivity to one parameter lies: time spans, speed and current ranges."""
    n = len(win.a)
    w = jac_col[:n] ** 2
    w[:-1] += jac_col[n:] ** 2  # a window's angle step to its neighbour
    if not np.any(w > 0):
        return "-"
    order = np.argsort(w)[::-1]
    top = order[: np.searchsorted(np.cumsum(w[order]) / w.sum(), 0.8) + 1]
    top = np.sort(top)
    spans = []
    t = win.t_mid
    gap = 3 * float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    lo = hi = t[top[0]]
    for k in top[1:]:
        if t[k] - hi > gap:
            spans.append((lo, hi))
            lo = t[k]
        hi = t[k]
    spans.append((lo, hi))
    spans = sorted(spans, key=lambda s: s[1] - s[0], reverse=True)[:3]
    text = ", ".join(f"{a:.2f}-{b:.2f} s" for a, b in sorted(spans))
    sp = win.speed[top]
    cu = win.current[top]
    return (
        f"{text} ({len(top)} windows; electrical speed {sp.min():.4g}..{sp.max():.4g} rad/s, "
        f"mean |i| {cu.min():.3g}..{cu.max():.3g} A)"
    )


def _identify_windows(
    win: _Windows,
    hold: dict[str, float],
    options: IdentifyOptions,
    others: list[_Windows] | None = None,
    steady_only: bool = False,
    reposition: Callable[..., list[_Windows]] | None = None,
) -> Identification:
    """Fit every parameter not held, then judge each by its standard error.

    A parameter that is not identified stays in the fit (a nuisance, so that
    it biases nothing else) but is refused: not reported, not written.
    ``others`` are the same record's windows at other placements: the fit
    is repeated on each (same model, same windows kept), and the spread of
    those fits adds to the jackknife's variance. A parameter that the record
    determines does not move with the windows' placement; one that only
    the model's small errors determine (an inductance from steady states
    alone, where it is a second-order term) moves, while the jackknife,
    which keeps the placement, can report it to a few percent.

    With only steady windows (``steady_only``, or the transients left out)
    the inductances are refused: in a steady state L_q i_q is in quadrature
    with the flux and changes its magnitude only to second order, while
    L_d i_d (MTPA) changes it to first order, so that a non-salient fit's
    L is L_d, consistently over blocks and placements (seen: the IPM's L
    40 % low with a standard error of 5 %). The transients' current steps,
    fitted with their speed, show L_q to first order.

    ``reposition(win, c, p)`` places the windows anew (all placements) by the
    speed that ``win``'s corrections ``c`` give, the torque taken from the current
    less the fitted sensor offsets (IPM with offsets, seed 0: L_q -6.3 ->
    -3.7 %). A window spans a fixed rotation of
    the speed it is placed by: placed by the base (a line across each
    transient, tens of rad/s off) the transients' windows span other
    rotations than the fit then finds, and their chords are fitted worse
    (IPM, seed 0: rms residual 30 % higher, L_q -7.5 % and L_d +23 %,
    against -2.4 % and -1.9 % placed by the fitted speed). So once the
    transients are accepted, the windows are placed by the fitted speed and
    fitted again (a second round moves L_q by 0.01 %).

    Before that the transients' fit is started a second time, at the estimate
    with the torque from the air gap's power (``reposition(win, None, p1)``), and
    the lower residual is kept: from the line, windows that span other
    rotations than the rotor's held the fit of the IPM's ramp record in a
    wrong minimum at two of five seeds (R -10.7 ohm, lambda_m 1.3 % off, the
    transients then left out); near zero speed the losses outweigh the
    mechanical power, so the terminals' power gives the torque's sign wrong
    there (the fitted speed 3 rad/s rms off through the reversal, 0.06 with
    the losses out).
    """
    reduce = _same
    names = list(PARAMETERS)
    notes = []
    user_hold = dict(hold)
    hold = dict(hold)
    no_current: dict[str, str] = {}
    i_max = float(np.max(win.current))
    if i_max <= max(10.0 * win.periods.sigma, NO_CURRENT_A):
        # nothing to see R, L or the inverter's errors through: only lambda_m
        line = (
            f"not identified: the current stayed at the noise level (at most {i_max:.2g} A); "
            "a recording under load identifies it"
        )
        for name in ("R", "L_q", "L_d"):
            if name not in hold:
                no_current[name] = f"{'L' if name == 'L_q' else name}: {line}"
        hold.update(
            {n: hold.get(n, 0.0) for n in ("R", "L_q", "L_d")},
            u_dt=0.0,
            offset_alpha=0.0,
            offset_beta=0.0,
        )
    offsets = _significant_offsets(win, hold, options) if not no_current else None
    if offsets is None:
        hold.update(offset_alpha=0.0, offset_beta=0.0)
    else:
        notes.append(
            f"current sensor offsets fitted: {offsets[0]:+.3g} A (alpha), {offsets[1]:+.3g} A "
            "(beta)"
        )
    start = _start(win, hold)
    if win.G.shape[1]:
        # first the windows whose speed is trusted; then all, with the speed
        # corrections, unless that contradicts them (lambda_m beyond 3 of
        # their standard errors: the transients' speed was not found)
        plain = _steady_part(win)
        if len(plain.a) >= 2 * len(PARAMETERS):
            p1 = _raw_fit(plain, hold, options, start)
            p = _raw_fit(win, hold, options, p1[:N_PAR])
            if reposition is not None:
                # a second start: the speed at the estimate, the torque with the
                # steady windows' losses and offsets; the better fit goes on
                win_e, *others_e = reposition(win, None, p1[:N_PAR])
                p_e = _raw_fit(win_e, hold, options, p1[:N_PAR])
                if _rms(p_e, win_e, True) < _rms(p, win, True):
                    win, others, p = win_e, others_e, p_e
            free1 = np.array([n not in hold for n in names])
            free1[3] &= bool(p1[3] != p1[2])
            free1[4] &= options.dead_time
            se1 = _jackknife(plain, p1, free1, bool(free1[3]), options.blocks)
            if free1[0] and abs(p[0] - p1[0]) > max(3.0 * se1[0], LAMBDA_AGREEMENT * p1[0]):
                notes.append(
                    f"transients: left out (with the speed fitted there, lambda_m moves "
                    f"{abs(p[0] / p1[0] - 1) * 100:.2g} % from the steady windows' value)"
                )
                win, reduce, steady_only = plain, _steady_part, True
            elif reposition is not None:
                win, *others = reposition(win, p[N_PAR:], p[:N_PAR])
                p = p[:N_PAR]
        else:
            win, reduce = _plain(win), _plain
            notes.append("transients: left out (too few steady windows to anchor them)")
    p = _raw_fit(win, hold, options, start if not win.G.shape[1] else p)
    salient = bool(p[3] != p[2]) or ("L_d" in hold and hold["L_d"] != hold.get("L_q"))
    if salient and "L_d" not in hold and not _d_current_moves(p, win):
        salient = False
        free_ns = np.array([n not in hold for n in names])
        free_ns[3] = False
        free_ns[4] &= options.dead_time
        p, _ = _fit(win, p, free_ns, False)
    while True:
        free = np.array([n not in hold for n in names])
        free[3] &= salient
        free[4] &= options.dead_time
        p, jac = _fit(win, p, free, salient)
        se = np.full(len(names), np.nan)
        se[free] = _jackknife(win, p, free, salient, options.blocks)
        if others:
            moved = [p[:N_PAR][free]]
            for other in others:
                other = reduce(other)
                if len(other.a) > free.sum() + 2:
                    moved.append(
                        _fit(other, p, free, salient, max_nfev=JACKKNIFE_STEPS)[0][:N_PAR][free]
                    )
            if len(moved) > 1:
                se[free] = np.hypot(se[free], np.std(moved, axis=0, ddof=1))
        refused: dict[str, str] = {}
        for k in np.flatnonzero(free[:4]):  # u_dt and the offsets are nuisances, never judged
            if not (p[k] > 0 and se[k] < options.max_relative_error * p[k]):
                refused[names[k]] = _reason(names[k], p[k], se[k], _d_spread(p, win))
        # a record that determines neither inductance does not tell a salient motor
        # either: its i_d spread is then the fitted angle's error, not the motor's
        if not (salient and free[2] and free[3] and "L_q" in refused and "L_d" in refused):
            break
        salient = False
        p[3] = p[2]
    if not salient and "L_d" not in hold:
        refused["L_d"] = _reason("L_d", spread=_d_spread(p, win))
    if steady_only:
        for name in ("L_q", "L_d"):
            if name not in hold:
                refused[name] = _reason(name, steady=True)
    refused.update(no_current)
    if "lambda_m" in refused:
        raise IdentificationError("nothing to identify: " + refused["lambda_m"].split(": ", 1)[-1])
    if not salient:
        p[3] = p[2]
    values = dict(zip(names, (float(x) for x in p)))
    std, points = {}, {}
    for col, k in enumerate(np.flatnonzero(free)):
        if names[k] not in refused:
            std[names[k]] = float(se[k])
            points[names[k]] = _points(win, jac[:, col])
    return Identification(
        values=values,
        std_errors=std,
        held={n: float(user_hold[n]) for n in names[:4] if n in user_hold},
        refused=refused,
        points=points,
        windows=len(win.a),
        delay=0,
        rms_residual=_rms(p, win, salient),
        salient=salient,
        notes=notes,
    )


def identify_recording(
    t: np.ndarray,
    i_ab: np.ndarray,
    v_ab: np.ndarray,
    n_p: int,
    omega_truth: np.ndarray | None = None,
    hold: dict[str, float] | None = None,
    options: IdentifyOptions = IdentifyOptions(),
) -> Identification:
    """Identify a motor from a recording: the speed from the truth, or estimated with n_p only.

    With ``omega_truth`` (mechanical [rad/s], at the samples) the speed is
    taken as it is. Without, it is the parameter-free ``frequency`` estimate
    where that is steady (:func:`steady_samples`), and in the transients,
    where the estimate lags, the rotor's mechanics are fitted with the
    parameters (:func:`speed_basis`).
    """
    from .estimators import FrequencyEstimator
    from .params import EstimatorParams, MotorParams

    if omega_truth is not None:
        result = identify(t, i_ab, v_ab, n_p * np.asarray(omega_truth), hold, options)
        result.notes.append("speed: the recording's truth")
        return result
    t = np.asarray(t, float)
    est = FrequencyEstimator(MotorParams(n_p=n_p), EstimatorParams(method="frequency"))
    batch = est.update(t, np.asarray(i_ab, float), np.asarray(v_ab, float))
    steady = steady_samples(t, batch.psi, batch.omega_hat, est.bandwidth)
    result = identify(
        t,
        i_ab,
        v_ab,
        n_p * batch.omega_hat,
        hold,
        options,
        trusted=steady,
        lead_s=1.0 / est.bandwidth,
    )
    result.notes.append(
        f"speed: parameter-free estimate (frequency), steady on {100 * steady.mean():.0f} % "
        "of the samples; in the transients the rotor's mechanics (torque from the current, "
        "one load step) fitted with the parameters"
    )
    return result
