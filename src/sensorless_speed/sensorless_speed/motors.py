"""Motors with published parameters, and FOC drive settings that suit them.

- ``TABLE_1``: the paper's Table 1 motor (FAST1M6030), in the paper's scaling.
- ``IPM_2K2``: a 2.2-kW, six-pole interior PMSM with L_q / L_d = 1.42, the
  machine of the 2.2-kW PMSM examples of motulator (Aalto University): n_p = 3,
  R_s = 3.6 ohm, L_d = 36 mH, L_q = 51 mH, psi_f = 0.545 Wb, J = 0.015 kg m^2,
  nominal 370 V, 4.3 A, 75 Hz, 14 N m, u_dc = 540 V; motulator's space vectors
  are peak-value scaled, so ``scaling`` is ``amplitude_invariant``. Its current
  limit 9 A is motulator's 1.5 x nominal peak current.
- ``TRACTION``: an automotive interior PMSM with L_q / L_d = 3.2, the motor of
  Brosch, Hanke, Wallscheid and Boecker, IEEE Trans. Power Electron. 36(1), 2021
  (gym-electric-motor's default PMSM): n_p = 3, R_s = 18 mOhm, L_d = 0.37 mH,
  L_q = 1.2 mH, psi_p = 66 mVs, J = 0.03883 kg m^2, 240 A and 3000 rpm nominal,
  400 A limit, u_dc = 300 V, peak-value space vectors (config/foc_traction.yaml).
"""

from __future__ import annotations

import math

from .params import DriveParams, MotorParams

TABLE_1 = MotorParams()

IPM_2K2 = MotorParams(
    R=3.6,
    L_d=0.036,
    L_q=0.051,
    lambda_m=0.545,
    n_p=3,
    j=0.015,
    f=0.0,
    tau_l=0.0,
    scaling="amplitude_invariant",
)

TRACTION = MotorParams(
    R=0.018,
    L_d=0.00037,
    L_q=0.0012,
    lambda_m=0.066,
    n_p=3,
    j=0.03883,
    f=0.0,
    tau_l=0.0,
    scaling="amplitude_invariant",
)

#: FOC settings of the traction motor (its test bench: the drive in torque control).
TRACTION_FOC = DriveParams(
    mode="foc",
    u_dc=300.0,
    i_max=400.0,
    current_bandwidth=3141.6,
    speed_bandwidth=50.0,
    anti_windup="realizable",
)

#: FOC settings for the Table 1 motor (u_dc chosen so 30 rad/s is well inside the range).
TABLE_1_FOC = DriveParams(mode="foc", u_dc=150.0, i_max=20.0)

#: FOC settings of the 2.2-kW motor: motulator's u_dc and current limit.
IPM_2K2_FOC = DriveParams(
    mode="foc",
    u_dc=540.0,
    i_max=9.0,
    current_bandwidth=2 * math.pi * 200.0,
    speed_bandwidth=2 * math.pi * 4.0,
)

#: Rated torque of the 2.2-kW motor [N m].
IPM_2K2_RATED_TORQUE = 14.0
