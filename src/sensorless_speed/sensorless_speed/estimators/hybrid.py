"""Model-assisted: ``frequency``'s parameter-free rate, corrected by a model-based flux
observer through ramp corners and torque steps (needs R, L_d, L_q, lambda_m).

The parameter-free rate carries the estimate wherever its disagreement with the model
observer is within the noise of their steady-state disagreement; where it is not (the
rate's filters and law lag a corner, or a torque step turns the current in the rotor
frame), the model's speed, with its steady-state bias against the parameter-free rate
taken out, carries it. Where the current is within its noise the model is left out
(its voltage is then the dead time's). Equations and their sources:
:mod:`sensorless_speed.tracking.model_observer` (:func:`~sensorless_speed.tracking.
model_step`, the reduced-order observer of Hinkkanen et al. 2018, and
:func:`~sensorless_speed.tracking.hybrid_step`, the fusion), docs/tracking.md.

The model is the motor section's R, L_d, L_q (or L) and lambda_m, typed in or written
by motor_identify; ``estimator.dead_time_voltage`` (the inverter's, [V] a phase) is
taken off the voltage as flux_pll takes it. A motor without a magnet (lambda_m 0) is
refused (use ``frequency``). Diagnostics say which source carries the estimate
(``model_weight``: 0 the parameter-free rate alone, 1 the model's correction in full),
the model's bias against the rate and the spread of their disagreement. The angle is
the observer's (the rotor's d axis, electrical).
"""

from __future__ import annotations

import math

from .. import kernels, tracking
from .frequency import FrequencyEstimator


class HybridEstimator(FrequencyEstimator):
    """frequency + the reduced-order model observer, fused by their disagreement."""

    method = "hybrid"

    def _reset_regression(self) -> None:
        super()._reset_regression()
        self._mo = tracking.fresh_model(self.motor.n_p * self.omega_hat, self.motor.lambda_m)

    def diagnostics(self) -> dict[str, float]:
        """frequency's, and the model's share of the estimate (``model_weight``, 0-1), its
        speed, its bias against the parameter-free rate and the disagreement's steady
        spread [rad/s mechanical] (NaN before it is learnt)."""
        mo = self._mo
        spread = mo[tracking.MO_SPREAD]
        return {
            **super().diagnostics(),
            "model_weight": mo[tracking.MO_WEIGHT],
            "model_speed": mo[tracking.MO_MODEL],
            "model_bias": mo[tracking.MO_BIAS],
            "model_voltage_residual": mo[tracking.MO_RESIDUAL],
            "model_spread": math.sqrt(spread) if spread < math.inf else math.nan,
        }

    def rotor_angle(self) -> float | None:
        """The observer's angle: the rotor d axis (electrical, rad)."""
        if self._mo[tracking.MO_HAVE] == 0.0:
            return None
        return self._reported_angle(self._mo[tracking.MO_THETA])

    def _pack(self, st) -> None:
        super()._pack(st)
        st[kernels.MODEL : kernels.MODEL + tracking.MODEL] = self._mo

    def _unpack(self, st) -> None:
        super()._unpack(st)
        self._mo = tuple(float(x) for x in st[kernels.MODEL : kernels.MODEL + tracking.MODEL])

    def _regress_step(self, t, dt, i1, i2, v1, v2) -> tuple[float, float, bool]:
        m = self.motor
        args = self._step_args(dt, i1, i2, v1, v2)
        w, exc, z, _, _, ci, cv, ni, nv, tr, cb, self._mo = tracking.hybrid_step(
            *args,
            self._mo,
            m.R,
            m.Ld,
            m.Lq,
            m.lambda_m,
            self.params.dead_time_voltage,
            self.params.voltage_delay,
        )
        return self._take_step(w, exc, z, ci, cv, ni, nv, tr, cb)
