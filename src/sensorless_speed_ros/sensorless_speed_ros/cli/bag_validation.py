"""One bag through the estimators: settings from a params file, the streamed run, the
notes a run prints. The per-bag work of speed_validate, which its fleet machinery
(:mod:`.fleet`) and speed_compare run as they are.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
from sensorless_speed.config import load_params_file
from sensorless_speed.estimators import ESTIMATORS, needs_voltage
from sensorless_speed.params import EstimatorParams, MotorParams, ParameterError
from sensorless_speed.scenarios import scenario_from_mapping
from sensorless_speed.validation import Validation, validate_stream

from ..bag import BagError, BagSamples, IndexBroken, SampleStream, read_samples, stream_samples


def load_settings(path: Path | None) -> tuple[MotorParams, EstimatorParams, list[float] | None]:
    """Motor and estimator parameters (speed_estimator section) and change times."""
    if path is None:
        return MotorParams(), EstimatorParams(), None
    est = load_params_file(path, "speed_estimator")
    motor = MotorParams.from_mapping(est.get("motor"))
    params = EstimatorParams.from_mapping(est.get("estimator"))
    changes = None
    try:
        sim = load_params_file(path, "motor_sim")
    except ParameterError:
        sim = None
    if sim and isinstance(sim.get("scenario"), dict):
        changes = scenario_from_mapping(sim["scenario"]).change_times()
    return motor, params, changes


def _items(samples: BagSamples):
    theta = samples.truth_theta
    if theta is None:
        theta = np.full(samples.truth_ns.shape, np.nan)
    yield "truth", samples.truth_ns, samples.truth_omega, theta
    yield "samples", samples.ns, samples.i_ab, samples.v_ab


def validate(
    samples: BagSamples,
    motor: MotorParams,
    params: EstimatorParams,
    methods: list[str],
    change_times: list[float] | None = None,
    variances: dict[str, np.ndarray] | None = None,
    reset_jump_s: float = 0.5,
) -> tuple[list[dict], dict[str, np.ndarray], np.ndarray, np.ndarray | None]:
    """Run each method over the samples; rows of metrics, estimates, t and omega.

    The samples go through the live node's EstimationSession in recording
    order (:func:`sensorless_speed.validation.validate_stream`, in memory):
    outlier stamps are rejected and a confirmed jump of the stamps (a
    restart, a loop) resets the estimator, as live. Metrics are computed on
    the last run (after the last reset), with its own time origin; ``resets``
    and ``runs`` in each row say how many there were. The truth is matched run
    by run when it has as many runs as the samples. With ``variances`` (a dict
    to fill), the variance after every sample is stored there per method.
    ``omega`` is the truth interpolated onto the sample times (held beyond its
    first and last stamp); ``t`` is seconds from the bag's first sample.
    """
    v = validate_stream(
        _items(samples),
        motor,
        params,
        methods,
        change_times,
        reset_jump_s=reset_jump_s,
        variances=variances is not None,
    )
    try:
        t, estimates, omega, var = v.arrays()
        if variances is not None:
            variances.update(var)
        return v.rows, estimates, t, omega
    finally:
        v.close()


def _notes_before(stream: SampleStream) -> None:
    """The notes on what the bag holds that are known before the run."""
    if stream.current_only:
        print("note: inputs: current only (no voltage in the bag)", file=sys.stderr)
    for note in stream.ignored:
        print(f"note: ignoring topic {note}", file=sys.stderr)


def _notes_read(summary: dict) -> None:
    """The notes known once the bag was read: zero sequence, unpaired, malformed."""
    for label, key in (("current", "zero_current"), ("voltage", "zero_voltage")):
        if summary[key] is not None:
            print(
                f"note: phase {label}s (abc): largest zero-sequence part {summary[key]:.3g}",
                file=sys.stderr,
            )
    if summary["unpaired"]:
        print(
            f"note: {summary['unpaired']} current/voltage samples without a partner were skipped",
            file=sys.stderr,
        )
    if summary["malformed"]:
        print(f"note: {summary['malformed']} malformed batches were skipped", file=sys.stderr)


def run_bag(
    path: Path,
    roles: dict[str, str],
    joint: str | None,
    motor: MotorParams,
    params: EstimatorParams,
    methods: list[str],
    changes: list[float] | None,
    variances: bool,
) -> tuple[Validation, dict]:
    """Stream a bag through the methods (columns spilled to the temp folder).

    Returns the :class:`Validation` (close it) and the stream's summary. A bag
    whose index breaks part-way is read again from its complete messages; a
    bag that mixes pairs and batches is read whole (they are sorted by stamp).
    """

    def run(items) -> Validation:
        return validate_stream(
            items,
            motor,
            params,
            methods,
            changes,
            variances=variances,
            directory=tempfile.gettempdir(),
        )

    stream = stream_samples(path, roles, joint)
    try:
        _check_methods(stream, methods)
        _notes_before(stream)
        if stream.label == "pairs+batches":  # one timeline, sorted by stamp: read whole
            samples = read_samples(path, roles, joint)
            v = run(_items(samples))
            if samples.warning:
                print(f"warning: {samples.warning}", file=sys.stderr)
            return v, {k: getattr(samples, k) for k in stream.summary()}
        try:
            v = run(stream.items())
        except IndexBroken:  # read it again from its complete messages
            stream.close()
            stream = stream_samples(path, roles, joint, recovered=True)
            v = run(stream.items())
        if stream.warning_line:  # after the run: a bag with nothing usable gets one line
            print(f"warning: {stream.warning_line}", file=sys.stderr)
        return v, stream.summary()
    finally:
        stream.close()


def _check_methods(stream: SampleStream, methods: list[str]) -> None:
    """Drop (with a note) or refuse the methods that need a voltage the bag lacks."""
    if not stream.current_only:
        return
    need = [m for m in methods if needs_voltage(m)]
    if need and len(need) == len(methods):
        raise BagError(
            f"{stream.path}: current without voltage; method {need[0]} needs "
            "the voltage (frequency and frequency_rls run on the current alone)"
        )
    if need:
        print(f"note: no voltage in the bag: skipping {', '.join(need)}", file=sys.stderr)
        methods[:] = [m for m in methods if not needs_voltage(m)]


def resolve_methods(names: list[str] | None, params: EstimatorParams) -> list[str]:
    """The methods to run: as named (``all`` for every one), else the params file's."""
    methods = list(names or [params.method])
    if "all" in methods:
        methods = list(ESTIMATORS)
    bad = [m for m in methods if m not in ESTIMATORS]
    if bad:
        raise ParameterError(f"unknown method {bad[0]!r} (known: {', '.join(ESTIMATORS)}, all)")
    return methods


def _notes_after(v: Validation, summary: dict) -> None:
    _notes_read(summary)
    if v.truth_cols is None:
        print(
            "note: no truth (motor/joint_state) in the bag: error metrics are null", file=sys.stderr
        )
