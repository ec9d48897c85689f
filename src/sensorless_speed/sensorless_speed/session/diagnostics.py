"""The diagnostics of an estimation session: one report a period, from the counters and
the statistics of the window since the last one.

Levels: 0 OK, 1 WARN, 2 ERROR, 3 STALE (DiagnosticStatus numbering). Key values: the
estimate and its variance, the regression's last psi and phi, the excitation (share of
the window's samples above the method's noise floor), the residual (RMS and relative to
the estimate), every input counter (:mod:`sensorless_speed.session`), the input rate and
latency, the inputs in use, the method's own values, and the error against the truth
where there is one ("no truth" otherwise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class Window:
    """Statistics since the last diagnostics snapshot."""

    samples: int = 0
    used: int = 0
    rejected: int = 0
    nonfinite: int = 0
    bad_stamp: int = 0
    outlier: int = 0
    excited: int = 0
    phi2_sum: float = 0.0
    res2_sum: float = 0.0
    err2_sum: float = 0.0
    err_n: int = 0
    latency_sum: float = 0.0
    latency_max: float = 0.0
    latency_n: int = 0
    resets: int = 0
    malformed: int = 0
    unpaired: int = 0
    missing: int = 0


def diagnose(
    session,
    w: Window,
    unpaired: int,
    period_s: float,
    since_input_s: float | None,
    stale_timeout_s: float = 2.0,
    residual_warn: float = 0.05,
    excitation_warn: float = 0.5,
) -> tuple[int, str, dict]:
    """(level, message, key values) of ``session`` for its window ``w`` (just closed), in
    which ``unpaired`` half-samples were dropped."""
    self = session
    est = self.estimator
    phi_rms = math.sqrt(w.phi2_sum / w.excited) if w.excited else 0.0
    res_rms = math.sqrt(w.res2_sum / w.excited) if w.excited else 0.0
    rel_res = res_rms / (phi_rms * max(abs(est.omega_hat), 1.0)) if phi_rms > 0 else 0.0
    values: dict = {
        "method": self.params.method,
        "omega_hat": est.omega_hat,
        "variance": est.variance,
        "psi": self.last_psi,
        "phi": self.last_phi,
        # share of the window's samples above the method's noise floor
        "excitation": w.excited / w.used if w.used else 0.0,
        "residual_rms": res_rms,
        "residual_relative": rel_res,
        "samples_in": self.samples_in,
        "samples_used": self.samples_used,
        "samples_rejected": self.samples_rejected,
        "samples_nonfinite": self.samples_nonfinite,
        "stamps_bad": self.stamps_bad,
        "stamps_outlier": self.stamps_outlier,
        "samples_unpaired": self.pairer.dropped,
        "samples_pending": self.pairer.pending,
        "samples_unexcited": est.counters.unexcited,
        "samples_missing": self.samples_missing,
        "batches_malformed": self.batches_malformed,
        "resets": self.resets,
        "input_rate_hz": w.samples / period_s if period_s > 0 else 0.0,
        "latency_ms": w.latency_sum / w.latency_n if w.latency_n else "n/a",
        "latency_max_ms": w.latency_max if w.latency_n else "n/a",
        "inputs": self.inputs,
        "samples_current_only": self.current_only,
        "samples_voltage_late": self.voltage_late,
        **self.zero,
        **est.diagnostics(),
    }
    truth = self.truth
    if truth.seen:
        values["error"] = truth.error_last if truth.error_last is not None else "n/a"
        rms = truth.error_rms
        values["error_rms"] = rms if rms is not None else "n/a"
    else:
        values["error"] = "no truth"
        values["error_rms"] = "no truth"

    problems: list[str] = []
    if since_input_s is None:
        return (
            3,
            f"waiting for input ({self.input_hint})",
            values,
        )
    if since_input_s > stale_timeout_s:
        return 3, f"no input for {since_input_s:.1f} s", values
    if w.samples and w.rejected >= 0.5 * w.samples:
        reset = f"; {self.last_event}" if w.resets else ""
        return (
            2,
            (
                f"most samples rejected ({w.nonfinite} non-finite, {w.bad_stamp} bad "
                f"stamps, {w.outlier} outlier stamps of {w.samples}){reset}"
            ),
            values,
        )
    if w.malformed and not w.samples:
        return 2, f"{w.malformed} malformed batches, no usable samples", values
    if w.resets:
        problems.append(self.last_event)
    if w.rejected:
        problems.append(
            f"{w.rejected} samples rejected ({w.nonfinite} non-finite, "
            f"{w.bad_stamp} bad stamps, {w.outlier} outlier stamps)"
        )
    if w.malformed:
        problems.append(f"{w.malformed} malformed batches")
    if unpaired:
        problems.append(f"{unpaired} unpaired samples")
    if w.missing:
        problems.append(f"{w.missing} samples missing (gaps in the stamps)")
    if w.used and w.excited < excitation_warn * w.used:
        problems.append(
            f"low excitation: estimate held ({100 * w.excited / w.used:.0f} % of the "
            "samples above the noise floor)"
        )
    elif rel_res > residual_warn:
        problems.append(f"high residual ({100 * rel_res:.1f} % of the estimate)")
    if problems:
        return 1, "; ".join(problems), values
    return 0, "converged and excited", values
