"""speed_estimator_managed driven through the lifecycle_msgs services, as `ros2 lifecycle`
drives it: configure, activate, deactivate (state kept), cleanup, shutdown; a bad
parameter fails configure."""

from __future__ import annotations

import math

import pytest
from helpers import INSTALL_LIB, RosContext
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from test_nodes_inprocess import Injector, Probe, _good


class Lifecycle:
    def __init__(self, ctx, name="speed_estimator"):
        import rclpy

        self.ctx = ctx
        node = ctx.add(rclpy.create_node("lifecycle_client", context=ctx.context))
        self.get = node.create_client(GetState, f"/{name}/get_state")
        self.change = node.create_client(ChangeState, f"/{name}/change_state")

    def _call(self, client, req):
        assert self.ctx.spin_until(lambda: client.service_is_ready(), 20.0)
        fut = client.call_async(req)
        assert self.ctx.spin_until(fut.done, 20.0)
        return fut.result()

    def state(self) -> int:
        return self._call(self.get, GetState.Request()).current_state.id

    def transition(self, tid: int) -> bool:
        req = ChangeState.Request()
        req.transition.id = tid
        return self._call(self.change, req).success


def test_managed_node_through_its_transitions(procs, domain):
    p = procs.run(
        [
            str(INSTALL_LIB / "speed_estimator_managed"),
            "--ros-args",
            "-p",
            "estimator.method:=frequency",
            "-p",
            "diagnostics_period:=0.25",
        ],
        "managed",
    )
    ctx = RosContext(domain)
    try:
        lc = Lifecycle(ctx)
        inj = Injector(ctx)
        probe = Probe(ctx)
        assert lc.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert lc.transition(Transition.TRANSITION_CONFIGURE)
        assert lc.state() == State.PRIMARY_STATE_INACTIVE
        assert ctx.spin_until(lambda: inj.i.get_subscription_count() > 0, 20.0)
        k = 0

        def send(n):
            nonlocal k
            for _ in range(n):
                inj.pair(k * 1_000_000, *_good(k))
                k += 1

        def counted(n):
            return ctx.spin_until(
                lambda: probe.diag and int(probe.diag[-1][2]["samples_in"]) >= n, 20.0
            )

        send(300)  # inactive: estimated, not published
        assert counted(300) and not probe.speed
        assert lc.transition(Transition.TRANSITION_ACTIVATE)
        assert lc.state() == State.PRIMARY_STATE_ACTIVE
        send(200)
        assert ctx.spin_until(lambda: probe.speed and probe.speed[-1][0] == 499 * 1_000_000, 20.0)
        w_active = probe.speed[-1][1]
        assert lc.transition(Transition.TRANSITION_DEACTIVATE)
        n_pub = len(probe.speed)
        send(200)  # deactivated: the state goes on, nothing is published
        assert counted(700)
        assert len(probe.speed) == n_pub
        assert lc.transition(Transition.TRANSITION_ACTIVATE)
        send(1)
        assert ctx.spin_until(lambda: probe.speed[-1][0] == 700 * 1_000_000, 20.0)
        # the estimate continued through the inactive samples (no restart from 0)
        assert (
            math.isfinite(probe.speed[-1][1])
            and abs(probe.speed[-1][1] - w_active) < 0.5 * abs(w_active) + 1
        )
        assert int(probe.diag[-1][2]["resets"]) == 0
        assert lc.transition(Transition.TRANSITION_DEACTIVATE)
        assert lc.transition(Transition.TRANSITION_CLEANUP)
        assert lc.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert ctx.spin_until(lambda: inj.i.get_subscription_count() == 0, 20.0)
        assert lc.transition(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
    finally:
        ctx.close()
    assert p.wait(20) == 0, p.output()
    assert "configured (inactive" in p.output() and "cleaned up" in p.output()


def test_bad_parameter_fails_configure(procs, domain):
    p = procs.run(
        [str(INSTALL_LIB / "speed_estimator_managed"), "--ros-args", "-p", "motor.L:=-1.0"],
        "managed_bad",
    )
    ctx = RosContext(domain)
    try:
        lc = Lifecycle(ctx)
        assert lc.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert not lc.transition(Transition.TRANSITION_CONFIGURE)
        assert lc.state() == State.PRIMARY_STATE_UNCONFIGURED
    finally:
        ctx.close()
    assert "configure failed: invalid parameter: motor.L" in p.output()
    assert p.stop() == 0


@pytest.mark.parametrize("name", ["speed_estimator_managed"])
def test_managed_executable_is_installed(name):
    assert (INSTALL_LIB / name).is_file()
