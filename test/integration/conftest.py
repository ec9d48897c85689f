"""Fixtures of the integration tests (processes are stopped by PID, always)."""

from __future__ import annotations

import pytest
from helpers import Proc, RosContext, new_domain_id, ros_env


@pytest.fixture
def domain() -> int:
    return new_domain_id()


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
