"""Open-loop voltage drive of the paper's section 4, equations (37)-(40).

The amplitude A and the electrical frequency xi follow their set-points A0 and
xi0 through lambda1 lambda2 / ((p + lambda1)(p + lambda2)), realised as two
first-order stages in series. The voltage is v = A [cos(phase), sin(phase)].

The paper writes the phase as xi(t) t. Its derivative is xi + t dxi/dt, so the
literal form makes the applied frequency jump by t dxi/dt whenever xi moves
(a 6 rad/s step at t = 200 s would pass through frequencies hundreds of times
too high). We integrate the phase instead, d phase/dt = xi, which is what the
paper's figures show: the speed moves smoothly from xi0/n_p to the new value.
"""

from __future__ import annotations

import math

from .params import DriveParams

#: Names of the drive's state variables, in state-vector order.
DRIVE_STATE = ("A1", "A", "xi1", "xi", "phase")


def drive_derivatives(
    A1: float, A: float, xi1: float, xi: float, A0: float, xi0: float, drive: DriveParams
) -> tuple[float, float, float, float, float]:
    """Right-hand side of the set-point filters (39)-(40) and the phase.

    Returns d/dt of (A1, A, xi1, xi, phase).
    """
    l1 = drive.lambda1
    l2 = drive.lambda2
    return (l1 * (A0 - A1), l2 * (A1 - A), l1 * (xi0 - xi1), l2 * (xi1 - xi), xi)


def voltage(A: float, phase: float) -> tuple[float, float]:
    """Stator voltage (37)-(38) [V] for amplitude A [V] and phase [rad]."""
    return A * math.cos(phase), A * math.sin(phase)
