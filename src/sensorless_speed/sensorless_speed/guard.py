"""The encoder guard: a real encoder checked against the sensorless estimate, and the
estimate in its place while the encoder fails.

Measurements. The encoder gives the rotor's mechanical position theta_k (and maybe its
velocity); the estimator gives the electrical angle phi and speed omega_hat of the
rotor, known only up to the pole pitch the estimate started in and off by its own
delay. Their difference in electrical radians,

    d_k = wrap(phi(t_k) - n_p theta_k),

(phi carried to the encoder's stamp at omega_hat), is a constant offset c (the pole
pitch, the delay at a steady speed) while both are healthy. The guard learns c as the
circular mean of d over ``learn_tau`` seconds (only while healthy), and judges the
residual r_k = wrap(d_k - c). The class of a fault is judged once, when the residual
leaves the limit (a residual that keeps growing wraps around and would say anything
later), except that a "jump" may turn out to be a noise burst.

Limits. The angle limit is ``angle_limit`` (20 degrees electrical, the limit of VESC's
observer monitor) or ``sigmas`` times the residual's measured RMS while healthy,
whichever is larger: at low speed and idle the estimate's angle is noisy, and its own
scatter raises the limit instead of raising false alarms. The speed limit is
``speed_limit`` relative to max(|omega_hat|, ``min_speed``). Below ``min_speed``
(electrical) the angle is not judged at all (no back-EMF, no angle to check against).

Faults (``fault``), judged at each encoder sample and by :meth:`EncoderGuard.check`:

- ``dropout``: no encoder sample for ``timeout`` seconds;
- ``disconnect``: samples arrive without a finite position;
- when |r| crosses the limit, the window of the last ``window`` samples says why:
  ``stuck`` (the encoder did not move while the estimate moved), ``flip`` (it moved
  the other way), ``scale`` (it moved by another ratio than 1, beyond ``scale_band``:
  wrong counts per revolution), ``jump`` (one step carried the residual over),
  ``noise`` (the steps scatter: several large ones of both signs), else ``slip``
  (the offset drifted: lost counts);
- ``speed``: the encoder's velocity, where it sends one, beyond the speed limit.

Source. The encoder while it is healthy; from a fault on, the estimate, converted to a
continuous mechanical position that carries on from the encoder's last good one
(theta = (phi_unwrapped - c) / n_p), so the switch makes no step; back to the encoder
after ``hold`` seconds in which every residual stayed within the limit.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class GuardConfig:
    """Settings of the encoder guard (module docstring).

    Attributes
    ----------
    n_p : int
        Pole pairs.
    angle_limit : float
        Smallest angle limit [rad electrical] (0.35: 20 degrees, VESC's monitor).
    speed_limit : float
        Speed residual limit, relative [-].
    timeout : float
        An encoder silent this long has dropped out [s].
    hold : float
        Healthy this long before the encoder is used again [s].
    sigmas : float
        The limit is at least this many RMS of the healthy residual [-].
    learn_tau : float
        Memory of the offset and of the residual's RMS [s]: long against a fault's
        drift (a count slip), short against the drift of the estimate's delay with the
        speed.
    min_speed : float
        Below this electrical speed the angle is not judged [rad/s].
    window : int
        Encoder samples a fault's class is judged over.
    scale_band : float
        A ratio of the encoder's motion to the estimate's outside 1 +- this is a wrong
        scale [-].
    """

    n_p: int
    angle_limit: float = 0.35
    speed_limit: float = 0.1
    timeout: float = 0.05
    hold: float = 0.5
    sigmas: float = 6.0
    learn_tau: float = 1.0
    min_speed: float = 20.0
    window: int = 8
    scale_band: float = 0.2


def _wrap(x: float) -> float:
    return (x + math.pi) % (2.0 * math.pi) - math.pi


class EncoderGuard:
    """Judges an encoder against the estimate and says which to use (module docstring)."""

    def __init__(self, config: GuardConfig):
        self.cfg = config
        #: "encoder" or "estimate"
        self.source = "encoder"
        #: the fault class in force ("" while healthy)
        self.fault = ""
        #: stamp [s] the source or the fault last changed
        self.since = 0.0
        #: switches of the source since start
        self.switches = 0
        #: the last residuals: angle [rad electrical], speed [relative]
        self.angle_residual = 0.0
        self.speed_residual = 0.0
        self._c = None  # offset as a unit phasor (re, im); None: not learnt
        self._var = 0.0  # the healthy residual's mean square [rad^2]
        self._est = None  # (t, phi, omega_e, phi unwrapped)
        self._enc_t = None
        self._enc_theta = None  # last finite encoder position [rad mech]
        self._out = (math.nan, math.nan)  # published (position, velocity)
        self._healthy_since = None
        self._recent: deque = deque(maxlen=config.window + 1)  # (theta_enc, phi_unwrapped, r)
        self._nan_since = None
        self._learn_t = None
        self._departed = 0  # samples since the residual was last within half the limit
        self._anchor = None  # encoder position [rad mech] when the estimate took over
        self._anchor_phi = None  # the estimate's unwrapped angle then

    # -- inputs -----------------------------------------------------------------------
    def estimate(self, t: float, angle: float | None, omega: float) -> None:
        """The estimator's newest sample: electrical angle [rad] (None: no angle yet) and
        mechanical speed [rad/s] at stamp t [s]."""
        omega_e = self.cfg.n_p * omega
        if angle is None or not math.isfinite(angle) or not math.isfinite(omega_e):
            return
        if self._est is None:
            unwrapped = angle
        else:
            unwrapped = self._est[3] + _wrap(angle - self._est[1])
        self._est = (t, angle, omega_e, unwrapped)
        if self.source == "estimate":
            self._publish_estimate(t)

    def encoder(self, t: float, position: float, velocity: float | None = None) -> None:
        """An encoder sample: mechanical position [rad] (and velocity [rad/s]) at t [s]."""
        cfg = self.cfg
        if not math.isfinite(position):
            self._enc_t = t  # a message came: not a dropout
            if self._nan_since is None:
                self._nan_since = t
            if t - self._nan_since >= cfg.timeout:
                self._fail(t, "disconnect")
            return
        self._nan_since = None
        self._enc_t = t
        fault = ""
        if self._est is not None:
            t_e, phi, omega_e, unwrapped = self._est
            dt = t - t_e
            phi_t = phi + omega_e * dt
            unw_t = unwrapped + omega_e * dt
            d = _wrap(phi_t - cfg.n_p * position)
            if self._c is None:
                self._c = (math.cos(d), math.sin(d))
            r = _wrap(d - math.atan2(self._c[1], self._c[0]))
            self.angle_residual = r
            self._recent.append((position, unw_t, r))
            judged = abs(omega_e) >= cfg.min_speed
            limit = max(cfg.angle_limit, cfg.sigmas * math.sqrt(self._var))
            self._departed = 0 if abs(r) <= 0.5 * limit else self._departed + 1
            if judged and abs(r) > limit:
                # the class is judged once, when the residual leaves; a jump's first
                # sample looks like a noise burst's, so a "jump" is judged again
                fault = self.fault if self.fault not in ("", "dropout") else ""
                if fault in ("", "jump"):
                    judged_now = self._classify(limit)
                    fault = judged_now if not fault or judged_now == "noise" else fault
            if velocity is not None and math.isfinite(velocity) and judged:
                ref = max(abs(omega_e) / cfg.n_p, cfg.min_speed / cfg.n_p)
                self.speed_residual = (velocity - omega_e / cfg.n_p) / ref
                if not fault and abs(self.speed_residual) > cfg.speed_limit:
                    fault = "flip" if velocity * omega_e < 0 else "speed"
            if not fault and self.source == "encoder":
                self._learn(d, r, t)
        if fault:
            self._fail(t, fault)
        elif self.source == "estimate":
            self._maybe_fail_back(t)
        if self.source == "encoder":
            self._enc_theta = position
            self._out = (position, velocity if velocity is not None else self._out[1])

    def check(self, now: float) -> None:
        """Time passing without encoder samples (call it periodically): dropout."""
        if self._enc_t is not None and now - self._enc_t >= self.cfg.timeout:
            self._fail(now, "dropout")

    # -- output -------------------------------------------------------------------------
    @property
    def position(self) -> float:
        """The published mechanical position [rad] of the source in use."""
        return self._out[0]

    @property
    def velocity(self) -> float:
        """The published mechanical velocity [rad/s] of the source in use."""
        return self._out[1]

    @property
    def angle_limit(self) -> float:
        """The angle limit in force [rad electrical]."""
        return max(self.cfg.angle_limit, self.cfg.sigmas * math.sqrt(self._var))

    # -- inside ---------------------------------------------------------------------------
    def _learn(self, d: float, r: float, t: float) -> None:
        t_prev = self._learn_t
        self._learn_t = t
        h = 0.0 if t_prev is None else max(t - t_prev, 0.0)
        g = -math.expm1(-h / self.cfg.learn_tau)
        cr, ci = self._c
        cr += g * (math.cos(d) - cr)
        ci += g * (math.sin(d) - ci)
        norm = math.hypot(cr, ci) or 1.0
        self._c = (cr / norm, ci / norm)
        self._var += g * (r * r - self._var)

    def _classify(self, limit: float) -> str:
        """Why the residual left: judged over the samples since it was last within half
        the limit (at most ``window``), re-judged at every sample beyond the limit."""
        rec = list(self._recent)[-(min(self._departed, self.cfg.window) + 1) :]
        if len(rec) < 2:
            return "jump"
        enc = self.cfg.n_p * (rec[-1][0] - rec[0][0])
        est = rec[-1][1] - rec[0][1]
        steps = [rec[k][2] - rec[k - 1][2] for k in range(1, len(rec))]
        big = [x for x in steps if abs(x) > 0.5 * limit]
        if len(big) >= 2 and min(big) < 0 < max(big):
            return "noise"
        moving = abs(est) > 0.5 * limit
        if moving and abs(enc) < 0.1 * abs(est):
            return "stuck"
        if moving and enc / est < -0.5:
            return "flip"
        if len(big) == 1:
            return "jump"
        if moving and abs(enc / est - 1.0) > self.cfg.scale_band:
            return "scale"
        return "slip"

    def _fail(self, t: float, fault: str) -> None:
        self._healthy_since = None
        if self.source == "encoder":
            self.source = "estimate"
            self.switches += 1
            self.since = t
            self._anchor = self._enc_theta
            self._anchor_phi = None if self._est is None else self._est[3]
            self._publish_estimate(t)
        if fault != self.fault:
            self.fault = fault
            self.since = t

    def _publish_estimate(self, t: float) -> None:
        """The estimate as a continuous mechanical position from the encoder's last one."""
        if self._est is None:
            return
        t_e, _, omega_e, unwrapped = self._est
        unw = unwrapped + omega_e * max(t - t_e, 0.0)
        anchor = self._anchor
        if anchor is None:
            c = 0.0 if self._c is None else math.atan2(self._c[1], self._c[0])
            pos = (unw - c) / self.cfg.n_p
        else:
            if self._anchor_phi is None:
                self._anchor_phi = unw
            pos = anchor + (unw - self._anchor_phi) / self.cfg.n_p
        self._out = (pos, omega_e / self.cfg.n_p)

    def _maybe_fail_back(self, t: float) -> None:
        if self._healthy_since is None:
            self._healthy_since = t
        elif t - self._healthy_since >= self.cfg.hold:
            self.source = "encoder"
            self.fault = ""
            self.since = t
            self.switches += 1
            self._healthy_since = None
