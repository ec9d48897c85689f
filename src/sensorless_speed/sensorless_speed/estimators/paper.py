"""The paper's estimator: regression (33) with the gradient law (34).

Needs only L, lambda_m and n_p. Exact when the voltage is aligned with the
back-EMF; otherwise biased (see :func:`~sensorless_speed.regression.paper_steady_state_estimate`).
"""

from __future__ import annotations

import numpy as np

from ..regression import paper_regression
from .base import SpeedEstimator


class PaperEstimator(SpeedEstimator):
    """psi = a_v sin(phi_i), phi = n_p (lambda_m sin(phi_i) - a_i L), law (34)."""

    method = "paper"

    def _reset_regression(self) -> None:
        pass

    def _regress(self, t, dt, i1, i2, v1, v2) -> tuple[np.ndarray, np.ndarray]:
        return paper_regression(i1, i2, v1, v2, self.motor)
