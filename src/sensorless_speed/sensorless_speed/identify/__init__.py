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

The package: :mod:`.options` (what is fitted, how it is asked), :mod:`.windows` (the
integration windows), :mod:`.speed_model` (the speed in steady states and transients),
:mod:`.residuals` ((I2), (I3) and their Jacobian), :mod:`.fit` (the fit, its standard
errors and refusals), :mod:`.report` (what was found and what determined it).
"""

from __future__ import annotations

from .fit import PLACEMENTS, identify, identify_recording
from .options import PARAMETERS, UNITS, IdentificationError, IdentifyOptions
from .report import Identification
from .speed_model import speed_basis, steady_samples, with_speed_basis
from .windows import current_noise, make_windows, sign_vector

__all__ = [
    "PARAMETERS",
    "PLACEMENTS",
    "UNITS",
    "Identification",
    "IdentificationError",
    "IdentifyOptions",
    "current_noise",
    "identify",
    "identify_recording",
    "make_windows",
    "sign_vector",
    "speed_basis",
    "steady_samples",
    "with_speed_basis",
]
