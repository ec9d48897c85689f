"""Shared fixtures: simulated records (cached per run, records.py) and synthetic signals."""

from __future__ import annotations

import os

import pytest

# DDS stays on loopback in every test process (the Makefile sets it too).
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("MPLBACKEND", "Agg")

from records import simulated
from sensorless_speed.params import DriveParams, MotorParams
from sensorless_speed.scenarios import constant, paper_step


@pytest.fixture(scope="session", autouse=True)
def _shared_records(tmp_path_factory, worker_id):
    """Simulated records go to the run's temporary root, which xdist's workers share
    (records.py: each simulated once per run)."""
    import records

    base = tmp_path_factory.getbasetemp()
    records.DIR = (base.parent if worker_id != "master" else base) / "records"
    yield
    records.DIR = None


@pytest.fixture(scope="session")
def motor() -> MotorParams:
    return MotorParams()


@pytest.fixture(scope="session")
def steady_60(motor):
    """10 s at xi0 = 60 rad/s, A0 = 60 V, 1 kHz: the first segment of paper_step."""
    return simulated(constant(xi0=60.0, duration=10.0), motor, DriveParams(), sample_rate=1000.0)


@pytest.fixture(scope="session")
def short_step(motor):
    """paper_step compressed: the frequency step at 4 s, 16 s in all."""
    sc = paper_step(step_time=4.0, duration=16.0)
    return sc, simulated(sc, motor, DriveParams(), sample_rate=1000.0)


# CI runs the property tests with a fixed seed (reproducible); locally they explore.
from hypothesis import settings  # noqa: E402

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
