"""The integration windows of the chord equation (I1): placed along a fixed electrical
rotation, their integrals of the voltage, current and the phase currents' signs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.special import erf

from ..frames import clarke, inverse_clarke
from .options import IdentifyOptions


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
    TA: np.ndarray  # start time less the record's end [s] (<= 0: the drift's clock)
    TB: np.ndarray  # end time less the record's end [s]
    B1: np.ndarray  # int (t - t_end) i dt [A s^2] (complex): R's drift
    T1: np.ndarray  # int (t - t_end) dt [s^2]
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
    # the drift's clock: time before the record's end at each period's middle
    age = 0.5 * (t[:-1] + t[1:]) - t[-1]
    PB1, PT1 = _prefix(age * i_mean * dt), _prefix(age * dt)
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
        TA=t[a] - t[-1],
        TB=t[b] - t[-1],
        B1=PB1[b] - PB1[a],
        T1=PT1[b] - PT1[a],
        periods=_Periods(i0=i[:-1], dt=dt, sigma=sigma),
    )
