"""The tracking laws' constants: each a physical quantity, in electrical radians, a
fraction of the electrical speed, seconds or 1/s (the unit after each).

Where each was chosen and what the alternatives cost: docs/tracking.md.
"""

from __future__ import annotations

#: The offset estimates average over this many electrical radians (at most
#: offset_tau), and learn while omega_e offset_tau exceeds it [rad].
OFFSET_RADIANS = 20.0
#: The channels' noise estimates rise this much faster than they fall [-].
NOISE_UP = 10.0
#: A sample below sqrt(DROP2) |y| (the signal dropped) carries no rate.
DROP2 = 0.25
#: flux_pll's integrator bias follows the observer's corrections over this many
#: electrical radians [rad].
BIAS_RADIANS = 10.0
#: flux_pll's dead-time compensation fades in as |i|^2 / (the current's noise power)
#: rises from the first to the second [-] (|i| from 0.5 to 1.5 noise RMS): a current
#: within its noise has no direction its phases' signs could follow.
DEAD_TIME_FADE = (0.25, 2.25)
#: flux_pll's radial correction spans at least this many electrical radians [rad]: its
#: rate at most |omega_e| / OBSERVER_RADIANS (and at most ``observer_rate``).
OBSERVER_RADIANS = 1.0 / 3.0
#: A rate or instantaneous speed beyond this [rad/s] carries no information
#: (degenerate: every estimator and the kernel reject it).
MAX_SPEED = 1e9
#: Filter memory at most this many electrical radians [rad].
FILTER_RADIANS = 2.0
#: Bandwidth at most this fraction of |omega_e| [-].
BW_FRACTION = 0.25
#: Lowest bandwidth of the fast law [1/s] (start-up and low speed).
FAST_MIN = 20.0
#: The rates are averaged over one period of this harmonic of omega_e [-] at low speed.
COMB_HARMONIC = 6.0
#: The average spans at most this long [s] (near zero speed): its delay, half of it,
#: stays within half the time constant of the fast law at its floor (FAST_MIN below).
COMB_MAX = 0.05
#: The average's history holds this many rates (at most COMB_MAX at 20 kHz).
COMB_SAMPLES = 1024
#: After the signals appear the comb fades in over this many time constants of the
#: fast law at its floor (1 / FAST_MIN) [-]: while the law converges from omega0.
COMB_SETTLE = 4.0
#: Width of the canceller's notch at omega_e, a fraction of |omega_e| [-].
RIPPLE_WIDTH = 1.0 / 3.0
#: The canceller's band in units of FAST_MIN [rad/s electrical]: on from the first to
#: the second, fully to the third, off at the fourth (40, 60, 160, 240 rad/s).
RIPPLE_BAND = (2.0, 3.0, 8.0, 12.0)
#: The canceller starts this many time constants of the fast law at its floor after the
#: signals appear (0.3 s), when the law has converged from omega0 [-].
RIPPLE_SETTLE = 6.0
#: Lowest automatic PLL natural frequency of flux_pll [rad/s].
PLL_MIN = 50.0
#: flux_pll's PLL lags a constant electrical acceleration a by a / (3 w_n^2) in angle;
#: the automatic w_n >= sqrt(|a| / PLL_ANGLE) keeps that lag within PLL_ANGLE / 3 [rad].
PLL_ANGLE = 0.01
#: Smoothing of the bandwidth over this many of its time constants [-].
BW_SMOOTH = 5.0
#: RLS memory in units of 1/w_b [-] (the same noise as the tracker).
RLS_TIME_CONSTANTS = 2.0
#: The slow law stays within this many standard deviations of the fast one's noise.
TUBE = 3.0
#: Mean / geometric mean of a chi-square variable of one degree: e^(ln 2 + gamma).
EXP_LOG_CHI2 = 3.5622757
#: e^gamma: mean / geometric mean of an exponentially distributed variable.
EXP_GAMMA = 1.7810724179901979
#: Second differences averaged before a noise estimate counts (:mod:`.excitation`).
WARM_UP = 32
