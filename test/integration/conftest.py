"""Fixtures of the integration tests (processes are stopped by PID, always)."""

from __future__ import annotations

import pytest
from helpers import (
    SHORT_STEP,
    Proc,
    RosContext,
    new_domain_id,
    params,
    release_domain_id,
    ros_env,
)


@pytest.fixture
def domain():
    d = new_domain_id()
    yield d
    release_domain_id(d)


@pytest.fixture
def env(domain):
    return ros_env(domain)


@pytest.fixture(params=["single", "multi"])
def ros_ctx(request, domain):
    ctx = RosContext(domain, request.param)
    yield ctx
    ctx.close()


@pytest.fixture
def ros_single(domain):
    ctx = RosContext(domain, "single")
    yield ctx
    ctx.close()


@pytest.fixture
def procs(tmp_path, env):
    """Start child processes with procs.start(module, ros_args); all stopped at teardown."""
    started: list[Proc] = []

    class Starter:
        def start(self, module: str, ros_args: list[str], name: str | None = None) -> Proc:
            log = tmp_path / f"{name or module.rsplit('.', 1)[-1]}-{len(started)}.log"
            p = Proc.module(module, ros_args, env, log)
            started.append(p)
            return p

        def run(self, args: list[str], name: str) -> Proc:
            p = Proc(args, env, tmp_path / f"{name}-{len(started)}.log")
            started.append(p)
            return p

    yield Starter()
    for p in reversed(started):
        p.stop(timeout=10.0)


@pytest.fixture(scope="session")
def recorded_bag(tmp_path_factory):
    """A 3 s paper_step bag (batches of 50, truth every 10th sample) recorded live."""
    from helpers import DiagProbe, Proc, new_domain_id, ros_env, wait_recorded

    d = tmp_path_factory.mktemp("recorded")
    domain = new_domain_id()
    env = ros_env(domain)
    bag = d / "bag"
    rec = Proc.module(
        "sensorless_speed_ros.nodes.bag_recorder", ["-p", f"output:={bag}"], env, d / "rec.log"
    )
    sim = None
    ctx = RosContext(domain)
    try:  # the recorder is stopped by its PID whatever fails after its start
        probe = DiagProbe(ctx)
        sim = Proc.module(
            "sensorless_speed_ros.nodes.motor_sim",
            params(
                {
                    **SHORT_STEP,
                    "real_time_factor": "5.0",
                    "wait_for_subscribers": "1",
                    "truth_every": "10",
                }
            ),
            env,
            d / "sim.log",
        )
        assert sim.wait(60) == 0, sim.output()
        # 3001 samples in 61 batches, truth every 10th: all in before the stop
        counts = {"motor/samples_ab": 61, "motor/joint_state": 301}
        assert wait_recorded(ctx, probe, counts, 30.0), probe.last
    finally:
        ctx.close()
        if sim is not None:
            sim.stop()
        code = rec.stop()
    assert code == 0, rec.output()
    return bag
