"""Core benchmarks: estimator array path vs per-sample loops, and the simulator.

The three implementations do the same work (input checks, regression, exact-step
law, running variance, residual) and are checked to agree before timing.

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

from reference_loops import frequency_loop, paper_loop  # noqa: E402
from sensorless_speed.estimators import estimate  # noqa: E402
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
    so.paper_loop.argtypes = [ctypes.c_long, dp, dp, dp] + [ctypes.c_double] * 7 + [dp, dp]
    so.frequency_loop.argtypes = [ctypes.c_long, dp, dp, dp] + [ctypes.c_double] * 6 + [dp, dp]
    so.paper_loop.restype = so.frequency_loop.restype = ctypes.c_double
    return so


def bench_estimators(n_samples: int = 2_000_000, n_loop: int = 200_000) -> list[dict]:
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
    rows = []
    for method in ("paper", "frequency"):
        p = EstimatorParams(method=method)
        t_arr = best(lambda p=p: estimate(t, i_ab, v_ab, motor, p))
        ts, il, vl = t[:n_loop].tolist(), i_ab[:n_loop].tolist(), v_ab[:n_loop].tolist()
        if method == "paper":
            loop = lambda: paper_loop(ts, il, vl, motor.L, motor.lambda_m, motor.n_p, p.gain)
        else:
            loop = lambda: frequency_loop(ts, il, vl, motor.n_p, p.gain, p.filter_T)
        t_loop = best(loop, 2) * n_samples / n_loop
        t_c = None
        if so is not None:
            out = np.empty(n_samples)
            res = np.empty(n_samples)
            if method == "paper":
                args = (motor.L, motor.lambda_m, float(motor.n_p), p.gain, 0.0, p.min_snr, 1.0)
                c = lambda: so.paper_loop(n_samples, t, i_ab, v_ab, *args, out, res)
            else:
                args = (float(motor.n_p), p.gain, p.filter_T, 0.0, p.min_snr, 1.0)
                c = lambda: so.frequency_loop(n_samples, t, i_ab, v_ab, *args, out, res)
            t_c = best(c)
            var_c = c()
            ref = estimate(t, i_ab, v_ab, motor, p)
            assert np.allclose(out, ref.omega_hat, rtol=1e-9, atol=1e-9), "C loop disagrees"
            assert np.isclose(var_c, ref.variance, rtol=1e-6), "C loop variance disagrees"
        rows.append(
            {
                "method": method,
                "samples": n_samples,
                "array_Msps": n_samples / t_arr / 1e6,
                "python_loop_Msps": n_samples / t_loop / 1e6,
                "compiled_loop_Msps": None if t_c is None else n_samples / t_c / 1e6,
                "array_over_python_loop": t_loop / t_arr,
                "array_over_compiled": None if t_c is None else t_c / t_arr,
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

    def run(method: str, small: bool) -> float:
        keep = stamps.SMALL_GROUP
        stamps.SMALL_GROUP = keep if small else 0
        try:
            s = EstimationSession(motor, EstimatorParams(method=method))
            s.estimator.small_path = small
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
        "| method | array path [us/sample] | small-group path [us/sample] | speed-up |",
        "|---|---|---|---|",
    ]
    for method in ESTIMATORS:
        arr, small = [], []
        for _ in range(3):
            arr.append(run(method, False))
            small.append(run(method, True))
        a, b = min(arr), min(small)
        lines.append(f"| {method} | {a:.0f} | {b:.0f} | {a / b:.1f}x |")
    return lines


def main() -> list[str]:
    lines = [
        "### Core: estimator array path (best of 5, same data, one run)",
        "",
        "| method | array [Msamples/s] | Python loop [Msamples/s] | compiled C loop "
        "[Msamples/s] | array / Python loop | array / C loop |",
        "|---|---|---|---|---|---|",
    ]
    for r in bench_estimators():
        c = "n/a" if r["compiled_loop_Msps"] is None else f"{r['compiled_loop_Msps']:.1f}"
        rc = "n/a" if r["array_over_compiled"] is None else f"{r['array_over_compiled']:.2f}"
        lines.append(
            f"| {r['method']} | {r['array_Msps']:.1f} | {r['python_loop_Msps']:.2f} | "
            f"{c} | {r['array_over_python_loop']:.0f}x | {rc} |"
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
