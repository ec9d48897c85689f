"""Baseline: nonlinear flux observer with a phase-locked loop (needs R).

The flux observer of Ortega et al., "Estimation of rotor position and speed of
permanent magnet synchronous motors with guaranteed stability" (IEEE TCST 2011):
with the stator flux x = L i + lambda_m [cos(theta_e), sin(theta_e)] and
eta = x_hat - L i,

    d x_hat/dt = v - R i + (gamma / 2) eta (lambda_m^2 - |eta|^2)

drives |eta| to lambda_m, so that eta points along the rotor magnet. A type-2
PLL locks on the angle of eta,

    e = sin(angle(eta) - theta_pll),  d omega_pll/dt = k_i e,
    d theta_pll/dt = omega_pll + k_p e,   k_p = 2 w_n, k_i = w_n^2,

and the PLL's frequency d theta_pll/dt = omega_pll + k_p e, over n_p, is the
rotor's rate (the integrator omega_pll alone would lag a ramp of
acceleration a by 2 a / w_n). The PLL is type 2 (no steady lag on a ramp) and
frequency-assisted (it acquires lock from any start); its natural frequency
w_n is ``pll_bandwidth``, or with 0 (the default) a quarter of the electrical speed
(at least 50 rad/s), so that it keeps lock through the fast transients of
small motors (:func:`sensorless_speed.tracking.pll_step`), and at least
sqrt(|a_e| / 0.01 rad) for the speed law's electrical acceleration a_e: the loop
lags a constant acceleration by a_e / (3 w_n^2) in angle, so a ramp is followed
with at most 3.3 mrad of lag (:func:`sensorless_speed.tracking.pll_bandwidth`).

Speed law: the PLL's frequency is the rate that the frequency methods' law
tracks (:func:`sensorless_speed.tracking.tracker_step`, the same code): type 2,
the bandwidth from the rate's measured noise within a noise budget, held within
the noise of a fast law at a quarter of the electrical speed (at least 50/s,
the PLL's floor). The PLL needs its bandwidth for lock; the speed needs far less
in steady state: measured on the FOC cases (seed 0) the steady error fell
from 0.2-0.25 % (the PLL's frequency as it is) to 0.03-0.10 %. An explicit
``gain`` fixes the law's bandwidth (one alpha-beta law); diagnostics report the
law's bandwidth (``bandwidth``) and the PLL's (``pll_bandwidth``).

Salient motors: with L = L_q, eta = x - L_q i is the active flux of Boldea,
Paicu and Andreescu ("Active flux concept for motion-sensorless unified AC
drives", IEEE Trans. Power Electron. 23(5), 2008): aligned with the rotor d
axis like the magnet flux, of magnitude lambda_a = lambda_m + (L_d - L_q) i_d.
The correction drives |eta| to that lambda_a, with i_d the current's
projection on eta's own direction, and turns eta by the slope of lambda_a along
its angle: a normalised gradient step on |eta| - lambda_a, without which the
observer is unstable where gamma |(L_d - L_q) i_q| > |omega_e| lambda_a (a traction
IPMSM under load at low speed; :func:`sensorless_speed.tracking.flux_step`). For
L_d = L_q, lambda_a = lambda_m: the observer of Ortega et al. as before. The
voltage model needs no excitation floor (the flux comes from integrating v - R i,
which holds at zero current); every sample after the first is used.

Sensor offsets: the DC they leave in eta and the constant they feed the
integrator are taken out (:func:`sensorless_speed.tracking.flux_step`), learnt
above 200 rad/s electrical as the frequency methods' offsets; diagnostics
``flux_bias_alpha/beta`` report the integrator's input bias [V].

Discretisation per sample step: the voltage model v - R i over the step, the
recorded voltage placed by its delay (``voltage_delay``: the trapezoid for point
samples, the held voltage for a reference held after its stamp;
:func:`sensorless_speed.tracking.hold_fraction`), then the correction, along eta by
the exact solution of d(r^2)/dt = gamma r^2 (lambda_a^2 - r^2) (a logistic law,
stable for any step), then the PLL by forward Euler (its angle the sample's), then
the speed law. The observer is nonlinear and
has no linear-recurrence form. The step is written once, in plain floats
(:func:`sensorless_speed.tracking.flux_pll_step`): the compiled kernel
(:mod:`sensorless_speed.kernels`) runs it at C speed, Python runs it as it is
(tens of microseconds per sample, `bench_core.py`) without numba.
"""

from __future__ import annotations

from .. import kernels, tracking
from .tracked import TrackedEstimator


class FluxPLLEstimator(TrackedEstimator):
    """Ortega flux observer + PLL + type-2 speed law; psi = omega_pll / n_p, phi = 1."""

    method = "flux_pll"
    idle_bandwidth = tracking.PLL_MIN

    def _reset_regression(self) -> None:
        self._fx = tracking.fresh_flux(self.motor.n_p * self.omega_hat)
        self._reset_tracker()

    @property
    def _x(self) -> complex | None:
        """The stator flux estimate (None before the first sample)."""
        fx = self._fx
        return (
            complex(fx[tracking.FX_X_RE], fx[tracking.FX_X_IM]) if fx[tracking.FX_X_HAVE] else None
        )

    @property
    def flux_offset_drift(self) -> complex:
        """The observer's estimate of its integrator's input bias [V] (sensor offsets)."""
        return complex(self._fx[tracking.FX_BIAS_RE], self._fx[tracking.FX_BIAS_IM])

    def diagnostics(self) -> dict[str, float]:
        """The speed law's bandwidth [1/s], the PLL's natural frequency [rad/s] and
        the integrator's bias [V]."""
        d = self.flux_offset_drift
        return {
            "bandwidth": self.bandwidth,
            "pll_bandwidth": tracking.pll_bandwidth(
                self.params.pll_bandwidth,
                self._fx[tracking.FX_PLL_FREQ],
                self._tr[tracking.TR_FAST_ALPHA] * self.motor.n_p,
            ),
            "flux_bias_alpha": d.real,
            "flux_bias_beta": d.imag,
        }

    def rotor_angle(self) -> float | None:
        """The PLL's angle: the active flux's, i.e. the rotor d axis (electrical, rad)."""
        if self._fx[tracking.FX_X_HAVE] == 0.0:
            return None
        return self._reported_angle(self._fx[tracking.FX_THETA])

    def _pack(self, st) -> None:
        super()._pack(st)
        st[kernels.FLUX : kernels.FLUX + tracking.FLUX] = self._fx

    def _unpack(self, st) -> None:
        super()._unpack(st)
        self._fx = tuple(float(x) for x in st[kernels.FLUX : kernels.FLUX + tracking.FLUX])

    # -- the per-sample path (nonlinear: no array form) -------------------------
    def _regress_step(self, t, dt, i1, i2, v1, v2) -> tuple[float, float, bool]:
        m, p = self.motor, self.params
        gain = p.law_gain(self.method)
        try:
            w, z, ok, _, self._fx, self._tr = tracking.flux_pll_step(
                self._fx,
                self._tr,
                dt,
                i1,
                i2,
                v1,
                v2,
                m.L,
                m.R,
                m.lambda_m,
                m.Ld - m.Lq,
                p.observer_rate,
                p.pll_bandwidth,
                m.n_p,
                p.offset_tau,
                p.noise_tau,
                p.min_current * p.min_current,
                p.dead_time_voltage,
                p.voltage_delay,
                gain,
                p.noise_budget,
                p.min_bandwidth,
            )
        except (ZeroDivisionError, OverflowError, ValueError):
            # degenerate input (a flux of zero or beyond float range; the kernel gets
            # NaN where Python raises, and flux_pll_step restarts): no rate from this
            # sample, the observer starts again from the next one, the law holds
            self._fx = tracking.restart_flux(self._fx)
            w, z, ok = self._hold(dt), 0.0, False
        self._last = (w, ok, z)
        return (z, 1.0, True) if ok else (0.0, 0.0, False)
