"""The estimation methods, declared once: every registry, CLI choice and list derives from here.

A method is one module under :mod:`sensorless_speed.estimators` (its estimator
class, its per-sample step) and one :class:`Method` line in :data:`METHODS`. The
estimator registry (``estimators.ESTIMATORS``), ``EstimatorParams``' check of
``estimator.method`` and its default gains, the compiled kernel's dispatch
(``kernels.METHOD_CODES``), the command lines' ``--method`` choices, the docs'
method table (``python -m sensorless_speed.methods``) and the tests'
parametrisations read this table. Adding a method: its module, one line here,
its tests and docs (README, "Adding a method").

This module imports nothing of the package, so that the parameters (floor 1)
can check a name against it.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Literal

#: The per-sample step a method's compiled kernel runs (kernels.KERNEL_STEPS).
KernelStep = Literal["paper", "frequency", "flux_pll", "hybrid"]


@dataclass(frozen=True, kw_only=True)
class Method:
    """What the suite knows of one method.

    Attributes
    ----------
    name : str
        The ``estimator.method`` value.
    estimator : str
        ``module:Class`` of its estimator, the module under
        :mod:`sensorless_speed.estimators`.
    needs : str
        The motor parameters and signals it needs, as the README says it.
    summary : str
        What it is, in one line.
    needs_voltage : bool
        False where it runs on the current alone (no voltage measured).
    law : {"gradient", "tracking"}
        ``gradient``: the paper's law (34) with a gain in regressor units
        (``estimator.gain`` 0 means :data:`DEFAULT_GAIN`); ``tracking``: the
        type-2 speed law whose bandwidth comes from the signals when the gain is 0.
    kernel_step : {"paper", "frequency", "flux_pll", "hybrid"}
        The per-sample step the compiled kernel runs for it.
    rls : bool
        Solved by recursive least squares instead of the plain law.
    model_based : bool
        Needs the motor's model (L, lambda_m; R for flux_pll), not only n_p.
    has_angle : bool
        Gives the rotor's electrical angle (the virtual encoder's position).
    """

    name: str
    estimator: str
    needs: str
    summary: str
    needs_voltage: bool
    law: Literal["gradient", "tracking"]
    kernel_step: KernelStep
    rls: bool = False
    model_based: bool = False
    has_angle: bool = False


#: The paper's gain k of scenario 1, the default of the ``gradient`` methods.
DEFAULT_GAIN = 20.0

#: name -> Method, in the order the tools list them.
METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method(
            name="paper",
            estimator="paper:PaperEstimator",
            needs="L, lambda_m, n_p, current + voltage",
            summary="the paper's regression (33) and gradient law (34), faithfully: biased "
            "unless the voltage lies along the back-EMF",
            needs_voltage=True,
            law="gradient",
            kernel_step="paper",
            model_based=True,
        ),
        Method(
            name="frequency",
            estimator="frequency:FrequencyEstimator",
            needs="n_p; current, voltage or both",
            summary="rotation rates of the current and voltage (offsets removed, positive "
            "sequence), fused by their signal-to-noise ratios, type-2 law with a bandwidth "
            "from the signals; parameter-free",
            needs_voltage=False,
            law="tracking",
            kernel_step="frequency",
        ),
        Method(
            name="paper_rls",
            estimator="rls:PaperRLSEstimator",
            needs="same as paper",
            summary="(33) by recursive least squares: the same fixed point, a memory in seconds",
            needs_voltage=True,
            law="gradient",
            kernel_step="paper",
            rls=True,
            model_based=True,
        ),
        Method(
            name="frequency_rls",
            estimator="rls:FrequencyRLSEstimator",
            needs="same as frequency",
            summary="the same rates fitted by a weighted straight line (type 2)",
            needs_voltage=False,
            law="tracking",
            kernel_step="frequency",
            rls=True,
        ),
        Method(
            name="flux_pll",
            estimator="flux_pll:FluxPLLEstimator",
            needs="R, L (L_d, L_q), lambda_m, n_p, current + voltage",
            summary="baseline: Ortega flux observer (active flux for salient motors) + "
            "frequency-assisted type-2 PLL",
            needs_voltage=True,
            law="tracking",
            kernel_step="flux_pll",
            model_based=True,
            has_angle=True,
        ),
        Method(
            name="hybrid",
            estimator="hybrid:HybridEstimator",
            needs="R, L (L_d, L_q), lambda_m, n_p, current + voltage",
            summary="frequency, corrected by a model-based flux observer (Hinkkanen 2018) where "
            "they disagree beyond their noise: through ramp corners and torque steps",
            needs_voltage=True,
            law="tracking",
            kernel_step="hybrid",
            model_based=True,
            has_angle=True,
        ),
    )
}


def method(name: str) -> Method:
    """The declaration of ``name``; KeyError names the known ones."""
    try:
        return METHODS[name]
    except KeyError:
        raise KeyError(f"unknown method {name!r} (known: {', '.join(METHODS)})") from None


def names(**where: object) -> tuple[str, ...]:
    """The methods whose declaration has every given value, in table order:
    ``names(law="tracking")``, ``names(needs_voltage=False)``."""
    return tuple(
        m.name for m in METHODS.values() if all(getattr(m, k) == v for k, v in where.items())
    )


def markdown_table() -> str:
    """The README's "methods at a glance" table, from :data:`METHODS`."""
    rows = ["| method | needs | what it is |", "|---|---|---|"]
    rows += [f"| `{m.name}` | {m.needs} | {m.summary} |" for m in METHODS.values()]
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    """``python -m sensorless_speed.methods [--readme README.md]``: print the table, and
    write it into the README's block of this command."""
    import argparse

    from .docblocks import write_block

    ap = argparse.ArgumentParser(prog="python -m sensorless_speed.methods")
    ap.add_argument("--readme", help="file whose block of this command to rewrite")
    args = ap.parse_args(argv)
    table = markdown_table()
    print(table)
    if args.readme and not write_block(args.readme, "python -m sensorless_speed.methods", table):
        print(f"{args.readme}: no block of this command", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
