"""The encoder guard: a real encoder checked against the sensorless estimate, and the
estimate in its place while the encoder fails.

Measurements. The encoder gives the rotor's mechanical position theta (and maybe its
velocity); the estimator gives the electrical angle phi_k and speed omega_hat of the
rotor at its stamps t_k, known only up to the pole pitch the estimate started in and
off by its own delay. At each estimate, once an encoder reading at or after t_k is in,
their difference in electrical radians,

    d_k = phi_k - n_p theta(t_k),

(theta linear between the readings around t_k: the encoder is read faster than the
estimate is published, which may come a whole batch apart), is a constant offset c (the pole
pitch, the delay at a steady speed) while both are healthy. The guard learns c as the
mean of d over ``learn_tau`` seconds (only while healthy), and judges the residual
r_k = d_k - c. Both angles are kept continuous (the estimate's turns between two
samples from its speed, as the virtual encoder does), so a residual that grows between
two estimates a batch apart is not folded back into the limit. The class of a fault is
judged once, when the residual leaves the limit (later, the residual of a broken
encoder says little), except that a "jump" may turn out to be a noise burst.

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

Arming. Until the estimate has agreed with the encoder (above ``min_speed``, within
the limit) for ``hold`` seconds, the offset is learnt afresh at every disagreement and
no angle or speed fault is raised: an estimate that is still converging (a PLL
acquiring lock at start-up) is not yet a second opinion. Dropouts and disconnects are
said from the start, and switch the source once the guard is armed.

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
    window : float
        A fault's class is judged over at most this long [s].
    scale_band : float
        A ratio of the encoder's motion to the estimate's outside 1 +- this is a wrong
        scale [-].
    """

    n_p: int
    angle_limit: float = 0.35
    speed_limit: float = 0.1
    timeout: float = 0.1
    hold: float = 0.5
    sigmas: float = 6.0
    learn_tau: float = 1.0
    min_speed: float = 20.0
    window: float = 0.05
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
        self._c: float | None = None  # offset [rad electrical, continuous]; None: not learnt
        self._var = 0.0  # the healthy residual's mean square [rad^2]
        self._est = None  # (t, phi, omega_e, phi unwrapped)
        self._enc_t = None
        self._enc_theta = None  # last finite encoder position [rad mech]
        self._out = (math.nan, math.nan)  # published (position, velocity)
        self._healthy_since = None
        self._recent: deque = deque(maxlen=4096)  # (t, theta_enc, phi_unwrapped, r)
        self._nan_since = None
        self._readings: deque = deque(maxlen=256)  # (t, position, velocity), in stamp order
        self._pending: deque = deque(maxlen=4096)  # estimates waiting for the encoder
        self._history: deque = deque(maxlen=4096)  # (t, unwrapped, omega_e) of the estimates
        self._learn_t = None
        #: the estimate has agreed with the encoder for ``hold`` seconds (faults of the
        #: angle and speed are judged from then on)
        self.armed = False
        self._agree_since: float | None = None
        self._departed = 0  # samples since the residual was last within half the limit
        self._good: tuple[float, float] | None = None  # (encoder, estimate) last agreed
        self._good_t = -math.inf  # its stamp
        #: the stamp up to which the encoder's readings have been judged
        self.judged_until = -math.inf
        self._to_release: deque = deque(maxlen=4096)  # readings not yet judged
        self._anchor = None  # encoder position [rad mech] when the estimate took over
        self._anchor_phi = None  # the estimate's unwrapped angle then

    # -- inputs -----------------------------------------------------------------------
    def estimate(self, t: float, angle: float | None, omega: float) -> None:
        """The estimator's newest sample: electrical angle [rad] (None: no angle yet) and
        mechanical speed [rad/s] at stamp t [s]. It is judged against the encoder at its
        own stamp once an encoder reading at or after it is in."""
        omega_e = self.cfg.n_p * omega
        if angle is None or not math.isfinite(angle) or not math.isfinite(omega_e):
            return
        if self._est is None:
            unwrapped = angle
        else:
            # continuous: the turns between two estimates from the speed (they may be a
            # batch apart), the rest from the angle (as the virtual encoder does)
            t0, a0, w0, u0 = self._est
            turn = 0.5 * (w0 + omega_e) * (t - t0)
            unwrapped = u0 + turn + _wrap(angle - a0 - turn)
        self._est = (t, angle, omega_e, unwrapped)
        self._pending.append(self._est)
        self._history.append((t, unwrapped, omega_e))
        self._judge_pending()
        if self.source == "estimate":
            self._publish_estimate(t)

    def encoder(self, t: float, position: float, velocity: float | None = None) -> None:
        """An encoder sample: mechanical position [rad] (and velocity [rad/s]) at t [s]."""
        cfg = self.cfg
        self._enc_t = t  # a message came: not a dropout
        if not math.isfinite(position):
            if self._nan_since is None:
                self._nan_since = t
            if t - self._nan_since >= cfg.timeout:
                self._fail(t, "disconnect")
            return
        self._nan_since = None
        vel = velocity if velocity is not None and math.isfinite(velocity) else None
        if self._readings and t <= self._readings[-1][0]:
            return  # out of order: the readings are kept in stamp order
        self._readings.append((t, position, vel))
        self._to_release.append((t, position, vel))
        self._judge_pending()
        if self.source == "encoder":
            self._enc_theta = position
            self._out = (position, vel if vel is not None else self._out[1])

    def _judge_pending(self) -> None:
        """Judge the estimates whose stamps the encoder's readings now cover."""
        while self._pending and self._readings and self._pending[0][0] <= self._readings[-1][0]:
            est = self._pending.popleft()
            at = self._encoder_at(est[0])
            if at is not None:
                self._judge(est, *at)
            self.judged_until = max(self.judged_until, est[0])

    def released(self) -> list[tuple[float, float, float]]:
        """The readings judged since the last call, as they are to be published: (stamp,
        position, velocity) of the encoder where the estimate agreed with it, of the
        estimate (carried on from the last agreed state) from where it stopped agreeing.
        A reading waits until an estimate at or after its stamp has been judged: the
        published position then never shows what a failing encoder said (one estimate
        period of latency, the price of no step at the switch)."""
        out = []
        while self._to_release and self._to_release[0][0] <= self.judged_until:
            t, pos, vel = self._to_release.popleft()
            if self.source == "estimate" and t > self._good_t:
                pos, vel = self.position_at(t), self._out[1]
            out.append((t, pos, vel if vel is not None else math.nan))
        return out

    def _encoder_at(self, t: float) -> tuple[float, float | None] | None:
        """The encoder's position at t (linear between the readings around it) and its
        velocity; None before the oldest reading kept."""
        rd = self._readings
        if t < rd[0][0]:
            return None
        k = len(rd) - 1
        while rd[k][0] > t:
            k -= 1
        t0, p0, v0 = rd[k]
        if k + 1 < len(rd) and rd[k + 1][0] > t0:
            t1, p1, _ = rd[k + 1]
            if t1 - t0 > self.cfg.timeout:
                return None  # a gap in the readings (a dropout): nothing to judge by
            return p0 + (p1 - p0) * (t - t0) / (t1 - t0), v0
        return p0, v0

    def _judge(self, est, position: float, velocity: float | None) -> None:
        cfg = self.cfg
        t, _, omega_e, unwrapped = est
        fault = ""
        # continuous angles: no wrap, so that a residual that grows between two sparse
        # estimates is not folded back into the limit
        d = unwrapped - cfg.n_p * position
        if self._c is None:
            self._c = d
        r = d - self._c
        judged = abs(omega_e) >= cfg.min_speed
        limit = max(cfg.angle_limit, cfg.sigmas * math.sqrt(self._var))
        if not self.armed and judged:
            # not yet trusted: the estimate converging (a PLL acquiring lock) moves the
            # offset; learn it afresh until both agree for ``hold`` seconds
            if abs(r) > limit or self._agree_since is None:
                self._c = d
                self._var = 0.0
                self._agree_since = t
                r = 0.0
            elif t - self._agree_since >= cfg.hold:
                self.armed = True
        self.angle_residual = r
        self._recent.append((t, position, unwrapped, r))
        judged = judged and self.armed
        self._departed = 0 if abs(r) <= 0.25 * limit else self._departed + 1
        if judged and abs(r) > limit:
            # the class is judged once, when the residual leaves; a jump's first sample
            # looks like a noise burst's, so a "jump" is judged again
            fault = self.fault if self.fault not in ("", "dropout") else ""
            if fault in ("", "jump"):
                judged_now = self._classify(limit)
                fault = judged_now if not fault or judged_now == "noise" else fault
        if velocity is not None and judged:
            ref = max(abs(omega_e) / cfg.n_p, cfg.min_speed / cfg.n_p)
            self.speed_residual = (velocity - omega_e / cfg.n_p) / ref
            if not fault and abs(self.speed_residual) > cfg.speed_limit:
                fault = "flip" if velocity * omega_e < 0 else "speed"
        if not fault and self.source == "encoder":
            self._learn(d, r, t)
            if abs(r) <= 0.25 * limit:
                self._good = (position, unwrapped)  # the last state both agreed on
                self._good_t = t
        if fault:
            self._fail(t, fault)
        elif self.source == "estimate":
            self._maybe_fail_back(t)

    def check(self, now: float) -> None:
        """Time passing without encoder samples (call it periodically with the stamps'
        time): dropout."""
        if self._enc_t is not None and now - self._enc_t >= self.cfg.timeout:
            self.dropout(now)

    def dropout(self, t: float) -> None:
        """The encoder is silent (the caller's clock says so): the estimate takes over."""
        self._fail(t, "dropout")

    # -- output -------------------------------------------------------------------------
    @property
    def position(self) -> float:
        """The published mechanical position [rad] of the source in use."""
        return self._out[0]

    def position_at(self, t: float) -> float:
        """The published position carried to stamp t: the encoder's reading while it is
        in use, else the estimate extrapolated at its speed from its newest sample."""
        if self.source == "encoder" or self._est is None:
            return self._out[0]
        self._publish_estimate(t)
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
        self._c += g * (d - self._c)
        self._var += g * (r * r - self._var)

    def _classify(self, limit: float) -> str:
        """Why the residual left: judged over the estimates since it was last within a
        quarter of the limit (at most ``window`` seconds back)."""
        rec = list(self._recent)
        first = max(len(rec) - 1 - self._departed, 0)
        while first < len(rec) - 1 and rec[-1][0] - rec[first][0] > self.cfg.window:
            first += 1
        rec = rec[first:]
        if len(rec) < 2:
            return "jump"
        enc = self.cfg.n_p * (rec[-1][1] - rec[0][1])
        est = rec[-1][2] - rec[0][2]
        steps = [rec[k][3] - rec[k - 1][3] for k in range(1, len(rec))]
        big = [x for x in steps if abs(x) > 0.5 * limit]
        if len(big) >= 2 and min(big) < 0 < max(big):
            return "noise"
        moving = abs(est) > 0.25 * limit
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
        # before the estimate is armed it is no second opinion: the fault is said, the
        # source stays (a dropout at start-up is an encoder silent, not an estimate in use)
        if self.source == "encoder" and self.armed:
            self.source = "estimate"
            self.switches += 1
            self.since = t
            # from the last state both agreed on: the estimate's motion since then is added
            # to the encoder's position then (what the failing encoder said since is not)
            if self._good is not None:
                self._anchor, self._anchor_phi = self._good
            else:
                self._anchor = self._enc_theta
                self._anchor_phi = self._unwrapped_at(t) if self._history else 0.0
            self._publish_estimate(t)
        if fault != self.fault:
            self.fault = fault
            self.since = t

    def _unwrapped_at(self, t: float) -> float:
        """The estimate's continuous angle at t: linear between its samples around t,
        extrapolated at its speed beyond the newest (or before the oldest kept)."""
        h = self._history
        if t >= h[-1][0]:
            t0, u0, w0 = h[-1]
            return u0 + w0 * (t - t0)
        k = len(h) - 1
        while k > 0 and h[k - 1][0] > t:
            k -= 1
        if k == 0:
            t0, u0, w0 = h[0]
            return u0 + w0 * (t - t0)
        (t0, u0, _), (t1, u1, _) = h[k - 1], h[k]
        return u0 + (u1 - u0) * (t - t0) / (t1 - t0)

    def _publish_estimate(self, t: float) -> None:
        """The estimate as a continuous mechanical position from the encoder's position
        at the switch, carried to stamp t."""
        if not self._history:
            return
        unw = self._unwrapped_at(t)
        omega_e = self._history[-1][2]
        if self._anchor is None:
            pos = (unw - (self._c or 0.0)) / self.cfg.n_p
        else:
            pos = self._anchor + (unw - self._anchor_phi) / self.cfg.n_p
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
