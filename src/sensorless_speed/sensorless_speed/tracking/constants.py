"""The tracking laws' constants, declared once with their units.

:class:`TrackingConstants` holds the constants of the laws a user could question: each
a physical quantity in electrical radians, a fraction of the electrical speed, seconds
or 1/s, documented where it is declared; :data:`TRACKING` is the one instance the laws
run with, and the module names below (``OFFSET_RADIANS``...) are its values, which
numba compiles in as constants. The mathematical constants follow it. Where each was
chosen and what the alternatives cost: docs/tracking.md; the table of them all there
is written by ``python -m sensorless_speed.tracking --doc docs/tracking.md``.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field, fields


def _c(value, unit: str, doc: str):
    return field(default=value, metadata={"unit": unit, "doc": doc})


@dataclass(frozen=True, kw_only=True)
class TrackingConstants:
    """The constants of the tracking laws (front end, speed law, flux observer)."""

    offset_radians: float = _c(
        20.0,
        "rad",
        (
            "The offset estimates average over this many electrical radians (at most offset_tau),"
            " and learn while omega_e offset_tau exceeds it [rad]."
        ),
    )
    noise_up: float = _c(
        10.0,
        "-",
        "The channels' noise estimates rise this much faster than they fall [-].",
    )
    bias_radians: float = _c(
        10.0,
        "rad",
        (
            "flux_pll's integrator bias follows the observer's corrections over this many "
            "electrical radians [rad]."
        ),
    )
    dead_time_fade: tuple = _c(
        (0.25, 2.25),
        "-",
        (
            "flux_pll's dead-time compensation fades in as |i|^2 / (the current's noise power) "
            "rises from the first to the second [-] (|i| from 0.5 to 1.5 noise RMS): a current "
            "within its noise has no direction its phases' signs could follow."
        ),
    )
    observer_radians: float = _c(
        1.0 / 3.0,
        "rad",
        (
            "flux_pll's radial correction spans at least this many electrical radians [rad]: its "
            "rate at most |omega_e| / OBSERVER_RADIANS (and at most ``observer_rate``)."
        ),
    )
    filter_radians: float = _c(
        2.0,
        "rad",
        "Filter memory at most this many electrical radians [rad].",
    )
    bw_fraction: float = _c(
        0.25,
        "-",
        "Bandwidth at most this fraction of |omega_e| [-].",
    )
    fast_min: float = _c(
        20.0,
        "1/s",
        "Lowest bandwidth of the fast law [1/s] (start-up and low speed).",
    )
    comb_harmonic: float = _c(
        6.0,
        "-",
        "The rates are averaged over one period of this harmonic of omega_e [-] at low speed.",
    )
    comb_max: float = _c(
        0.05,
        "s",
        (
            "The average spans at most this long [s] (near zero speed): its delay, half of it, "
            "stays within half the time constant of the fast law at its floor (FAST_MIN below)."
        ),
    )
    comb_settle: float = _c(
        4.0,
        "-",
        (
            "After the signals appear the comb fades in over this many time constants of the fast"
            " law at its floor (1 / FAST_MIN) [-]: while the law converges from omega0."
        ),
    )
    ripple_width: float = _c(
        1.0 / 3.0,
        "-",
        "Width of the canceller's notch at omega_e, a fraction of |omega_e| [-].",
    )
    ripple_band: tuple = _c(
        (2.0, 3.0, 8.0, 12.0),
        "1/s per FAST_MIN",
        (
            "The canceller's band in units of FAST_MIN [rad/s electrical]: on from the first to "
            "the second, fully to the third, off at the fourth (40, 60, 160, 240 rad/s)."
        ),
    )
    ripple_settle: float = _c(
        6.0,
        "-",
        (
            "The canceller starts this many time constants of the fast law at its floor after the"
            " signals appear (0.3 s), when the law has converged from omega0 [-]."
        ),
    )
    pll_min: float = _c(
        50.0,
        "rad/s",
        "Lowest automatic PLL natural frequency of flux_pll [rad/s].",
    )
    pll_angle: float = _c(
        0.01,
        "rad",
        (
            "flux_pll's PLL lags a constant electrical acceleration a by a / (3 w_n^2) in angle; "
            "the automatic w_n >= sqrt(|a| / PLL_ANGLE) keeps that lag within PLL_ANGLE / 3 "
            "[rad]."
        ),
    )
    bw_smooth: float = _c(
        5.0,
        "-",
        "Smoothing of the bandwidth over this many of its time constants [-].",
    )
    rls_time_constants: float = _c(
        2.0,
        "-",
        "RLS memory in units of 1/w_b [-] (the same noise as the tracker).",
    )
    tube: float = _c(
        3.0,
        "-",
        "The slow law stays within this many standard deviations of the fast one's noise.",
    )
    model_bandwidth: float = _c(
        300.0,
        "rad/s",
        (
            "hybrid's model observer: lowest natural frequency of its speed loop [rad/s]; the "
            "error an acceleration step a leaves, a / w_o, decays as e^(-w_o t): 1/400 of it "
            "20 ms after a ramp's corner."
        ),
    )
    model_fraction: float = _c(
        0.5,
        "-",
        (
            "hybrid's model observer: its speed loop's natural frequency is at least this "
            "fraction of |omega_e| [-] (at high speed; below the fundamental)."
        ),
    )
    model_sigmas: tuple = _c(
        (3.0, 6.0),
        "-",
        (
            "hybrid: the model's correction fades in as the model and the parameter-free rate "
            "disagree by the first to the second number of standard deviations of their "
            "steady-state disagreement [-]: below, noise explains it."
        ),
    )
    model_angle: tuple = _c(
        (0.04, 0.08),
        "rad",
        (
            "hybrid: the model is left out as the voltage its flux correction supplies along d "
            "(a dead-time voltage not given, a wrong R), over its back-EMF |omega_e psi_a|, "
            "rises from the first to the second [rad]: the angle by which that error turns "
            "the model's flux."
        ),
    )
    model_speedup: tuple = _c(
        (3.0, 6.0),
        "-",
        (
            "hybrid: the model is used as its speed loop's natural frequency w_o rises from the "
            "first to the second multiple of the parameter-free fast law's bandwidth [-]: an "
            "acceleration change a leaves the law a / w_f behind and the model a / w_o; where "
            "the ratio is small (high speed) the model's noise costs more than it corrects."
        ),
    )
    model_current: tuple = _c(
        (6.0, 12.0),
        "-",
        (
            "hybrid: the model is used as the current rises from the first to the second "
            "multiple of its noise RMS [-]: a current within its noise leaves the model's "
            "voltage to the dead time and the sensors' offsets."
        ),
    )


#: The constants the laws run with.
TRACKING = TrackingConstants()

OFFSET_RADIANS = TRACKING.offset_radians
NOISE_UP = TRACKING.noise_up
BIAS_RADIANS = TRACKING.bias_radians
DEAD_TIME_FADE = TRACKING.dead_time_fade
OBSERVER_RADIANS = TRACKING.observer_radians
FILTER_RADIANS = TRACKING.filter_radians
BW_FRACTION = TRACKING.bw_fraction
FAST_MIN = TRACKING.fast_min
COMB_HARMONIC = TRACKING.comb_harmonic
COMB_MAX = TRACKING.comb_max
COMB_SETTLE = TRACKING.comb_settle
RIPPLE_WIDTH = TRACKING.ripple_width
RIPPLE_BAND = TRACKING.ripple_band
RIPPLE_SETTLE = TRACKING.ripple_settle
PLL_MIN = TRACKING.pll_min
PLL_ANGLE = TRACKING.pll_angle
BW_SMOOTH = TRACKING.bw_smooth
RLS_TIME_CONSTANTS = TRACKING.rls_time_constants
TUBE = TRACKING.tube
MODEL_BANDWIDTH = TRACKING.model_bandwidth
MODEL_FRACTION = TRACKING.model_fraction
MODEL_SIGMAS = TRACKING.model_sigmas
MODEL_CURRENT = TRACKING.model_current
MODEL_ANGLE = TRACKING.model_angle
MODEL_SPEEDUP = TRACKING.model_speedup

#: A rate or instantaneous speed beyond this [rad/s] carries no information
#: (degenerate: every estimator and the kernel reject it).
MAX_SPEED = 1e9
#: The comb's history holds this many rates (at most COMB_MAX at 20 kHz): its state's size.
COMB_SAMPLES = 1024
#: Mean / geometric mean of a chi-square variable of one degree: e^(ln 2 + gamma).
EXP_LOG_CHI2 = 3.5622757
#: e^gamma: mean / geometric mean of an exponentially distributed variable.
EXP_GAMMA = 1.7810724179901979
#: Second differences averaged before a noise estimate counts (:mod:`.excitation`).
WARM_UP = 32


def markdown_table() -> str:
    """The constants as a table (name, value, unit, meaning), for docs/tracking.md."""
    rows = ["| constant | value | unit | meaning |", "|---|---|---|---|"]
    for f in fields(TrackingConstants):
        value = getattr(TRACKING, f.name)
        rows.append(
            f"| `{f.name.upper()}` | {value!r} | {f.metadata['unit']} | {f.metadata['doc']} |"
        )
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    """Print the table; with ``--doc FILE`` write it into that file's block of this command."""
    import argparse

    from ..docblocks import write_block

    ap = argparse.ArgumentParser(prog="python -m sensorless_speed.tracking")
    ap.add_argument("--doc", help="file whose block of this command to rewrite")
    args = ap.parse_args(argv)
    table = markdown_table()
    print(table)
    command = "python -m sensorless_speed.tracking"
    if args.doc and not write_block(args.doc, command, table):
        print(f"{args.doc}: no block of {command!r}", file=sys.stderr)
        return 2
    return 0
