"""Simulated records shared by every test of a run, across pytest-xdist's workers.

A FOC record takes seconds to simulate (the salient motor's 3.5 s at 4 kHz with PWM:
about 10 s), and the same record serves many tests in many files. Each record is
simulated once per run: the first worker that asks simulates it and writes it (npz)
under the run's temporary root, a worker asking meanwhile waits on its lock, and the
others read it. The arrays handed out are read-only, so that a test that would change
a shared record fails instead of changing another test's input. The simulator is
deterministic: a cached record equals a fresh one bit for bit.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
from sensorless_speed.cases import foc_case
from sensorless_speed.simulate import Samples, simulate

CONFIG = Path(__file__).resolve().parents[1] / "config"
#: Where the run's records go (the session fixture in conftest.py points it at the run's
#: temporary root, which the workers share); None: no disk cache, memory only.
DIR: Path | None = None
_memo: dict[str, Samples] = {}


def simulated(
    scenario,
    motor=None,
    drive=None,
    sample_rate: float = 1000.0,
    duration: float | None = None,
    seed: int = 0,
    max_step: float = 2.5e-4,
) -> Samples:
    """:func:`sensorless_speed.simulate.simulate` (the same arguments), once per run."""
    from sensorless_speed.params import DriveParams, MotorParams

    motor = motor or MotorParams()
    drive = drive or DriveParams()
    args = (scenario, motor, drive, sample_rate, duration, seed, max_step)
    key = hashlib.sha256(repr(args).encode()).hexdigest()
    key = key[:32]
    if key in _memo:
        return _memo[key]
    if DIR is None:
        s = simulate(*args)
    else:
        DIR.mkdir(parents=True, exist_ok=True)
        path = DIR / f"{key}.npz"
        with open(DIR / f"{key}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # held while this worker simulates
            if path.is_file():
                with np.load(path) as z:
                    s = Samples(
                        **{f.name: z[f.name] if f.name in z else None for f in fields(Samples)}
                    )
            else:
                s = simulate(*args)
                arrays = {f.name: getattr(s, f.name) for f in fields(Samples)}
                tmp = DIR / f"{key}.partial.npz"
                np.savez(tmp, **{k: v for k, v in arrays.items() if v is not None})
                os.replace(tmp, path)
    for f in fields(Samples):
        x = getattr(s, f.name)
        if isinstance(x, np.ndarray):
            x.flags.writeable = False
    _memo[key] = s
    return s


def foc_record(config: str, seed: int | None = None, duration: float | None = None, **drive):
    """A FOC case of config/<config>.yaml with drive overrides: (samples, estimator motor,
    plant motor, drive, scenario, sample rate); ``seed`` None: the file's, ``duration``
    None: the scenario's."""
    sc, drv, est, plant, fs, seed0 = foc_case(CONFIG / f"{config}.yaml", drive)
    if duration is not None:
        sc = replace(sc, duration=duration)
    s = simulated(sc, plant, drv, fs, seed=seed0 if seed is None else seed)
    return s, est, plant, drv, sc, fs
