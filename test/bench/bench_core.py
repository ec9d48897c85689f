"""Core benchmarks: estimator numpy path and compiled kernel vs per-sample loops; simulator.

The implementations do the same work (input checks, regression, exact-step or
RLS law, running variance, residual) and are checked to agree before timing:
the numpy array path (kernel off), the numba kernel (sensorless_speed.kernels),
plain-Python loops (test/reference_loops.py for paper; the frequency methods'
own per-sample path, tracking.py run by Python, which is all they have without
numba) and C loops (ref_loops.c, cc -O2, every method).

All figures of one run are measured side by side on the same data, so their
ratios are meaningful on a shared, noisy machine; absolute numbers are not.
Each timing is the best of ``REPEAT`` runs.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from reference_loops import paper_loop  # noqa: E402
from sensorless_speed.methods import METHODS, names  # noqa: E402
from sensorless_speed.params import DriveParams, EstimatorParams, MotorParams  # noqa: E402
from sensorless_speed.scenarios import paper_step  # noqa: E402
from sensorless_speed.simulate import simulate  # noqa: E402

REPEAT = 5


def best(fn, repeat: int = REPEAT) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def compiled_loops():
    """Build ref_loops.c into a shared library; None when no C compiler is found."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        return None
    lib = Path(tempfile.mkdtemp()) / "ref_loops.so"
    subprocess.run(
        [cc, "-O2", "-shared", "-fPIC", "-o", str(lib), str(HERE / "ref_loops.c"), "-lm"],
        check=True,
    )
    so = ctypes.CDLL(str(lib))
    dp = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    head = [ctypes.c_long, dp, dp, dp]
    for name, n_double in (
        ("paper_loop", 7),
        ("frequency_loop", 9),
        ("paper_rls_loop", 8),
        ("frequency_rls_loop", 10),
        ("flux_pll_loop", 16),
    ):
        fn = getattr(so, name)
        fn.argtypes = head + [ctypes.c_double] * n_double + [dp, dp]
        fn.restype = ctypes.c_double
    return so


def _c_args(method: str, motor: MotorParams, p: EstimatorParams) -> tuple[str, tuple]:
    """The C loop of a method and its parameters (ref_loops.c)."""
    k = p.law_gain(method)
    if method == "paper":
        return "paper_loop", (motor.L, motor.lambda_m, float(motor.n_p), k, 0.0, p.min_snr, 1.0)
    tracking = (p.filter_T, p.offset_tau, p.noise_budget, p.min_bandwidth, 0.0, p.min_snr, 1.0)
    if method == "frequency":
        return "frequency_loop", (float(motor.n_p), k, *tracking)
    if method == "paper_rls":
        args = (motor.L, motor.lambda_m, float(motor.n_p), p.rls_memory(method), p.rls_prior)
        return "paper_rls_loop", (*args, 0.0, p.min_snr, 1.0)
    if method == "frequency_rls":
        return "frequency_rls_loop", (float(motor.n_p), k, p.rls_memory(method), *tracking)
    args = (motor.L, motor.R, motor.lambda_m, motor.Ld - motor.Lq, float(motor.n_p), k)
    args = (*args, p.noise_budget, p.min_bandwidth)
    tail = (p.offset_tau, p.noise_tau, p.min_current, p.dead_time_voltage, 0.0, 1.0)
    return "flux_pll_loop", (*args, p.observer_rate, p.pll_bandwidth, *tail)


METHODS = tuple(METHODS)


def bench_estimators(n_samples: int = 2_000_000, n_loop: int = 200_000) -> list[dict]:
    """numpy array path, compiled kernel, Python loop and C loop of every method."""
    from sensorless_speed.estimators import make_estimator

    from sensorless_speed import kernels

    motor = MotorParams()
    s = simulate(paper_step(step_time=4.0, duration=20.0), motor, DriveParams())
    reps = -(-n_samples // len(s.t))
    dt = 1e-3
    t = np.arange(reps * len(s.t)) * dt
    i_ab = np.tile(s.i_ab, (reps, 1))
    v_ab = np.tile(s.v_ab, (reps, 1))
    t, i_ab, v_ab = (
        t[:n_samples],
        np.ascontiguousarray(i_ab[:n_samples]),
        np.ascontiguousarray(v_ab[:n_samples]),
    )
    so = compiled_loops()
    kernels.warm_up()
    rows = []

    def run(p, kernel: bool):
        e = make_estimator(motor, p)
        e.kernel = kernel
        return e.update(t, i_ab, v_ab)

    for method in METHODS:
        p = EstimatorParams(method=method)
        # the frequency methods have no numpy array path: without numba they run the
        # per-sample steps of tracking.py in Python, which is their "Python loop"
        per_sample = method in names(kernel_step="frequency") + names(kernel_step="hybrid")
        t_arr = None if per_sample else best(lambda p=p: run(p, False))
        t_ker = best(lambda p=p: run(p, True)) if kernels.enabled() else None
        t_loop = None
        ts, il, vl = t[:n_loop].tolist(), i_ab[:n_loop].tolist(), v_ab[:n_loop].tolist()
        if method == "paper":
            k = p.law_gain(method)
            loop = lambda: paper_loop(ts, il, vl, motor.L, motor.lambda_m, motor.n_p, k)
            t_loop = best(loop, 2) * n_samples / n_loop
        elif per_sample:

            def loop(p=p):
                e = make_estimator(motor, p)
                e.kernel = False
                return e.update(t[:n_loop], i_ab[:n_loop], v_ab[:n_loop])

            t_loop = best(loop, 2) * n_samples / n_loop
        t_c = None
        # hybrid's model observer has no C twin (its frequency half is frequency's)
        if so is not None and method != "hybrid":
            out = np.empty(n_samples)
            res = np.empty(n_samples)
            name, args = _c_args(method, motor, p)
            fn = getattr(so, name)
            c = lambda fn=fn, args=args: fn(n_samples, t, i_ab, v_ab, *args, out, res)
            t_c = best(c)
            var_c = c()
            # 1e-4 rad/s: C's complex products round differently from the steps' real
            # arithmetic, and where the slow law is right at the tube's edge rounding
            # can flip the decision for a sample (1.6e-5 rad/s seen)
            tol = {"rtol": 1e-9, "atol": 1e-4 if per_sample else 1e-9}
            if per_sample:  # the Python path on the first n_loop samples, the kernel on all
                head = loop()
                assert np.allclose(out[:n_loop], head.omega_hat, **tol), method
                ref = run(p, True) if kernels.enabled() else None
            else:
                ref = run(p, False)
            if ref is not None:
                assert np.allclose(out, ref.omega_hat, **tol), f"C {method} disagrees"
                assert np.isclose(var_c, ref.variance, rtol=1e-6), f"C {method} variance"
            if t_ker is not None and not per_sample:
                k = run(p, True)
                assert np.allclose(k.omega_hat, ref.omega_hat, rtol=1e-12, atol=1e-12)
        rows.append(
            {
                "method": method,
                "samples": n_samples,
                "array_Msps": None if t_arr is None else n_samples / t_arr / 1e6,
                "kernel_Msps": None if t_ker is None else n_samples / t_ker / 1e6,
                "python_loop_Msps": None if t_loop is None else n_samples / t_loop / 1e6,
                "compiled_loop_Msps": None if t_c is None else n_samples / t_c / 1e6,
                "array_over_compiled": None if t_c is None or t_arr is None else t_c / t_arr,
                "kernel_over_compiled": None if t_c is None or t_ker is None else t_c / t_ker,
            }
        )
    return rows


def bench_simulator() -> dict:
    sc = paper_step()
    t0 = time.perf_counter()
    s = simulate(sc, MotorParams(), DriveParams(), sample_rate=1000.0)
    wall = time.perf_counter() - t0
    return {
        "scenario": "paper_step",
        "duration_s": sc.duration,
        "sample_rate_hz": 1000.0,
        "samples": len(s.t),
        "wall_s": wall,
        "sim_over_wall": sc.duration / wall,
    }


def bench_small_groups(n: int = 3000) -> list[str]:
    """One pair at a time through EstimationSession: the small-group path against the
    array path forced on (best of 3 each, interleaved)."""
    from sensorless_speed.estimators import ESTIMATORS
    from sensorless_speed.session import EstimationSession

    from sensorless_speed import stamps

    motor = MotorParams()
    k = np.arange(n)
    ns = (10**9 + k * 10**6).tolist()
    th = 0.3 * k
    i1, i2, v1, v2 = (x.tolist() for x in (np.cos(th), np.sin(th), -np.sin(th), np.cos(th)))

    def run(method: str, path: str) -> float:
        """us per pair on the numpy array path, the kernel or the float path."""
        keep = stamps.SMALL_GROUP
        stamps.SMALL_GROUP = 0 if path == "numpy" else keep
        try:
            s = EstimationSession(motor, EstimatorParams(method=method))
            s.estimator.small_path = path == "small"
            s.estimator.kernel = path == "kernel"
            t0 = time.perf_counter()
            for j in range(n):
                s.add_half("i", ns[j], i1[j], i2[j])
                s.add_half("v", ns[j], v1[j], v2[j])
                s.flush(ns[j])
            return (time.perf_counter() - t0) / n * 1e6
        finally:
            stamps.SMALL_GROUP = keep

    lines = [
        "",
        "One pair per call through EstimationSession (pairing, stamps, estimator, "
        "statistics), best of 3:",
        "",
        "| method | numpy array path [us/sample] | kernel [us/sample] | float path "
        "[us/sample] | numpy / float path |",
        "|---|---|---|---|---|",
    ]
    for method in ESTIMATORS:
        got: dict[str, list[float]] = {"numpy": [], "kernel": [], "small": []}
        for _ in range(3):
            for path in got:
                got[path].append(run(method, path))
        a, k, b = (min(got[x]) for x in ("numpy", "kernel", "small"))
        lines.append(f"| {method} | {a:.0f} | {k:.0f} | {b:.0f} | {a / b:.1f}x |")
    return lines


def main() -> list[str]:
    lines = [
        "### Core: estimators on 2 M samples (best of 5, same data, one run)",
        "",
        "| method | numpy array path [Msamples/s] | compiled kernel [Msamples/s] | Python loop "
        "[Msamples/s] | C loop [Msamples/s] | numpy / C | kernel / C |",
        "|---|---|---|---|---|---|---|",
    ]

    def f(x, spec):
        return "n/a" if x is None else format(x, spec)

    for r in bench_estimators():
        lines.append(
            f"| {r['method']} | {f(r['array_Msps'], '.1f')} | {f(r['kernel_Msps'], '.1f')} | "
            f"{f(r['python_loop_Msps'], '.2f')} | {f(r['compiled_loop_Msps'], '.1f')} | "
            f"{f(r['array_over_compiled'], '.2f')} | {f(r['kernel_over_compiled'], '.2f')} |"
        )
    sim = bench_simulator()
    lines += [
        "",
        f"Simulator: paper_step, {sim['duration_s']:g} s at 1 kHz "
        f"({sim['samples']} samples) in {sim['wall_s']:.1f} s wall "
        f"({sim['sim_over_wall']:.0f}x real time).",
    ]
    return lines + bench_small_groups()


if __name__ == "__main__":
    print("\n".join(main()))
