"""The tracking laws against an independent implementation: the C loops of
test/bench/ref_loops.c (written apart from tracking.py, in complex arithmetic), on the
paper's scenario, on the robot-joint motor under FOC with PWM and on bad input.

Agreement to 1e-4 rad/s: the two round differently, and where the slow law sits at
the tube's edge a rounding difference can flip its decision for a sample (1.6e-5 rad/s
seen on 300 k samples). A missing C compiler fails these tests: it does not skip them.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from records import simulated
from sensorless_speed.cases import foc_case
from sensorless_speed.estimators import make_estimator
from sensorless_speed.methods import names
from sensorless_speed.params import EstimatorParams

from sensorless_speed import tracking

BENCH = Path(__file__).resolve().parents[1] / "bench"
sys.path.insert(0, str(BENCH))
import bench_core  # noqa: E402

CONFIG = Path(__file__).resolve().parents[2] / "config"
#: The tracking methods the C loops mirror (hybrid's model observer has no C twin; its
#: parameter-free half is frequency's, checked here, and its fusion is tested on its own,
#: test_hybrid.py).
METHODS = tuple(m for m in names(law="tracking") if m != "hybrid")


@pytest.fixture(scope="module")
def so():
    # not skipped: the install needs gcc (the Python headers' packages compile with it),
    # and an oracle that silently does not run proves nothing
    lib = bench_core.compiled_loops()
    assert lib is not None, "no C compiler: the C reference loops could not be built (gcc)"
    return lib


def _c(so, method, motor, p, t, i, v):
    name, args = bench_core._c_args(method, motor, p)
    out = np.empty(len(t))
    res = np.empty(len(t))
    t, i, v = (np.ascontiguousarray(x, dtype=float) for x in (t, i, v))
    var = getattr(so, name)(len(t), t, i, v, *args, out, res)
    return out, var


def _python(method, motor, p, t, i, v, kernel):
    e = make_estimator(motor, p)
    e.kernel = kernel
    return e.update(t, i, v)


def _foc(name: str, duration: float):
    """A shipped FOC case cut at ``duration`` [s]: (simulation, estimator motor)."""
    from dataclasses import replace

    sc, drive, motor, plant, fs, seed = foc_case(CONFIG / f"{name}.yaml", {})
    return simulated(replace(sc, duration=duration), plant, drive, sample_rate=fs, seed=seed), motor


@pytest.fixture(scope="module")
def robot():
    return _foc("foc_robot_joint", 0.6)


@pytest.mark.parametrize("kernel", [False, True])
@pytest.mark.parametrize("method", METHODS)
def test_equals_the_c_loop_on_the_paper_scenario(so, motor, short_step, method, kernel):
    _, s = short_step
    p = EstimatorParams(method=method)
    out, var = _c(so, method, motor, p, s.t, s.i_ab, s.v_ab)
    r = _python(method, motor, p, s.t, s.i_ab, s.v_ab, kernel)
    np.testing.assert_allclose(r.omega_hat, out, rtol=1e-9, atol=1e-4)
    assert r.variance == pytest.approx(var, rel=1e-6)


@pytest.mark.parametrize("method", METHODS)
def test_equals_the_c_loop_on_the_robot_motor(so, robot, method):
    s, motor = robot
    p = EstimatorParams(method=method)
    out, _ = _c(so, method, motor, p, s.t, s.i_ab, s.v_ab)
    r = _python(method, motor, p, s.t, s.i_ab, s.v_ab, True)
    np.testing.assert_allclose(r.omega_hat, out, rtol=1e-9, atol=1e-4)
    # and the comparison is not vacuous: the estimate tracks the truth (idle, and
    # from 15 ms after the load step at 0.5 s)
    sel = ((s.t > 0.2) & (s.t < 0.5)) | (s.t > 0.515)
    assert np.max(np.abs(out[sel] - s.omega[sel]) / s.omega[sel]) < 0.01


@pytest.fixture(scope="module")
def through_zero():
    """The IPM's 3-pu/s ramp through zero (the harmonic comb at work), cut at 1.7 s."""
    return _foc("foc_ramps_ipm", 1.7)


@pytest.mark.parametrize("kernel", [False, True])
@pytest.mark.parametrize("method", names(kernel_step="frequency"))
def test_equals_the_c_loop_through_zero(so, through_zero, method, kernel):
    s, motor = through_zero
    p = EstimatorParams(method=method)
    out, _ = _c(so, method, motor, p, s.t, s.i_ab, s.v_ab)
    r = _python(method, motor, p, s.t, s.i_ab, s.v_ab, kernel)
    np.testing.assert_allclose(r.omega_hat, out, rtol=1e-9, atol=1e-4)
    # not vacuous: through zero (|omega| < 0.1 pu) within 1 % of that floor
    sel = (s.t > 1.4) & (np.abs(s.omega) < 15.71)
    assert sel.sum() > 200
    assert np.max(np.abs(out[sel] - s.omega[sel])) < 0.01 * 15.71


@pytest.mark.parametrize("kernel", [False, True])
@pytest.mark.parametrize("method", names(kernel_step="frequency"))
def test_equals_the_c_loop_with_the_ripple_canceller(so, method, kernel, monkeypatch):
    """The Table 1 motor at idle (60 rad/s electrical) with 0.1/0.15-A offsets under
    PWM, 1.2 s: the canceller of the rates' ripple at omega_e at work (not vacuous: the
    float path without it, RIPPLE_WIDTH 0, is more than 0.5 rad/s away)."""
    from dataclasses import replace

    sc, drive, motor, plant, fs, seed = foc_case(
        CONFIG / "foc_idle_load_step.yaml",
        {"converter": "pwm", "dead_time": 2e-6, "current_offset_a": 0.1, "current_offset_b": 0.15},
    )
    s = simulated(replace(sc, duration=1.2), plant, drive, sample_rate=fs, seed=seed)
    p = EstimatorParams(method=method)
    out, _ = _c(so, method, motor, p, s.t, s.i_ab, s.v_ab)
    r = _python(method, motor, p, s.t, s.i_ab, s.v_ab, kernel)
    np.testing.assert_allclose(r.omega_hat, out, rtol=1e-9, atol=1e-4)
    for holder in tracking.holders("RIPPLE_WIDTH"):
        monkeypatch.setattr(holder, "RIPPLE_WIDTH", 0.0)
    off = _python(method, motor, p, s.t, s.i_ab, s.v_ab, False)
    assert np.max(np.abs(off.omega_hat - out)[s.t > 0.5]) > 0.5


def test_an_edited_source_is_compiled_in_memory(monkeypatch):
    """The kernel's disk cache is keyed on the sources as this process imported them:
    edited since (another digest on disk), the cache is neither trusted nor stamped."""
    from sensorless_speed import kernels

    monkeypatch.setattr(kernels, "_IMPORTED_DIGEST", "0" * 64)
    assert kernels._drop_stale_cache() is False
    monkeypatch.setattr(kernels, "_IMPORTED_DIGEST", kernels._source_digest())
    assert kernels._drop_stale_cache() is True


@pytest.mark.parametrize("kernel", [False, True])
def test_flux_pll_with_a_dead_time_voltage_equals_the_c_loop(so, robot, kernel):
    # the dead-time compensation (expected signs of the currents over their measured
    # noise) is off by default: the cases above do not run it
    s, motor = robot
    p = EstimatorParams(method="flux_pll", dead_time_voltage=0.1)
    out, _ = _c(so, "flux_pll", motor, p, s.t, s.i_ab, s.v_ab)
    r = _python("flux_pll", motor, p, s.t, s.i_ab, s.v_ab, kernel)
    np.testing.assert_allclose(r.omega_hat, out, rtol=1e-9, atol=1e-4)
    plain, _ = _c(so, "flux_pll", motor, EstimatorParams(method="flux_pll"), s.t, s.i_ab, s.v_ab)
    assert np.max(np.abs(plain - out)) > 1e-3  # the compensation changed something


@pytest.mark.parametrize("method", METHODS)
def test_equals_the_c_loop_on_bad_input(so, motor, short_step, method):
    _, s = short_step
    rng = np.random.default_rng(9)
    n = 6000
    t, i, v = s.t[:n].copy(), s.i_ab[:n].copy(), s.v_ab[:n].copy()
    for k, kind in zip(rng.choice(np.arange(1, n), 300, replace=False), rng.integers(0, 5, 300)):
        if kind == 0:
            i[k, 0] = np.nan
        elif kind == 1:
            v[k, 1] = np.inf
        elif kind == 2:
            i[k, 1] = 1e13
        elif kind == 3:
            t[k] = t[k - 1]
        else:
            i[k] = 0.0
    p = EstimatorParams(method=method)
    out, _ = _c(so, method, motor, p, t, i, v)
    r = _python(method, motor, p, t, i, v, False)
    np.testing.assert_allclose(r.omega_hat, out, rtol=1e-9, atol=1e-4)
    assert r.n_rejected > 100


@pytest.mark.parametrize("kernel", [False, True])
def test_flux_pll_on_a_salient_motor_under_load_equals_the_c_loop(so, kernel):
    """The traction IPMSM's torque step at 0.2 pu (cut at 0.5 s): the observer's
    gradient step across eta (L_q / L_d 3.2 at 144 A) and the PLL's angle at the sample,
    given the dead-time voltage, against the C loop; not vacuous: within 1 % from 20 ms
    after the step (0.52 % measured, make compare)."""
    s, motor = _foc("foc_traction", 0.5)
    p = EstimatorParams(method="flux_pll", dead_time_voltage=6.0)
    out, _ = _c(so, "flux_pll", motor, p, s.t, s.i_ab, s.v_ab)
    r = _python("flux_pll", motor, p, s.t, s.i_ab, s.v_ab, kernel)
    np.testing.assert_allclose(r.omega_hat, out, rtol=1e-9, atol=1e-4)
    sel = s.t > 0.32
    assert np.max(np.abs(out[sel] - s.omega[sel]) / s.omega[sel]) < 0.01
