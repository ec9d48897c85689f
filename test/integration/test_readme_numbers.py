"""Every number of the results tables (docs/validation.md, docs/results.md) against an
expectation computed here, independently of the estimators: the truth recorded in the
bag or the simulation for the unbiased methods, the least-squares fixed point of the
paper's regression (33), written out below from the samples themselves, for ``paper``
and ``paper_rls``.

bags/results.json stays as a change detector (test_shipped_bags.py); this is the proof.
"""

from __future__ import annotations

import re
from functools import cache

import numpy as np
import pytest
from helpers import ROOT
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from sensorless_speed.methods import names
from sensorless_speed.params import MotorParams

# the README and the pages it links to (the tables live in docs/validation.md, docs/results.md)
README = "\n".join(
    p.read_text() for p in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
)
UNBIASED = names(law="tracking")
TYPES = get_typestore(Stores.ROS2_JAZZY)


def _table(header_start: str) -> list[list[str]]:
    lines = README.splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith(header_start))
    rows = []
    for line in lines[k + 2 :]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip("|").split("|")])
    assert rows, header_start
    return rows


def _paper_fixed_point(i: np.ndarray, v: np.ndarray, m: MotorParams) -> float:
    # (33) written out: psi = S / a_i, phi = n_p (lambda_m S / (a_i a_v) - L a_i);
    # the gradient law (34) and RLS settle at sum(phi psi) / sum(phi^2).
    a_i = np.hypot(i[:, 0], i[:, 1])
    a_v = np.hypot(v[:, 0], v[:, 1])
    ok = (a_i > 0) & (a_v > 0)  # an ADC reads exactly zero at times: no angle there
    i, v, a_i, a_v = i[ok], v[ok], a_i[ok], a_v[ok]
    S = i[:, 1] * v[:, 0] - i[:, 0] * v[:, 1]
    psi = S / a_i
    phi = m.n_p * (m.lambda_m * S / (a_i * a_v) - a_i * m.L)
    return float(np.sum(phi * psi) / np.sum(phi * phi))


@cache
def _bag_last_second(name: str):
    """Samples and truth of the bag's last second, decoded with rosbags' own CDR reader."""
    t, iv, truth_t, truth_w = [], [], [], []
    with Reader(ROOT / "bags" / name) as r:
        for c, _, raw in r.messages():
            msg = TYPES.deserialize_cdr(raw, c.msgtype)
            if c.topic.endswith("motor/samples_ab"):
                rows = np.asarray(msg.data).reshape(-1, 5)
                t.append(rows[:, 0])
                iv.append(rows[:, 1:])
            elif c.topic.endswith("motor/joint_state"):
                truth_t.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
                truth_w.append(msg.velocity[0])
    t, iv = np.concatenate(t), np.vstack(iv)
    truth_t, truth_w = np.array(truth_t), np.array(truth_w)
    last = t >= t[-1] - 1.0
    omega = float(np.mean(np.interp(t[last], truth_t, truth_w)))
    return t.shape[0], omega, iv[last, :2], iv[last, 2:]


def _motor_of(name: str) -> MotorParams:
    from sensorless_speed.config import load_params_file

    return MotorParams.from_mapping(
        load_params_file(ROOT / "config" / f"{name}.yaml", "speed_estimator").get("motor")
    )


SHIPPED = _table("| bag | method | samples |")


@pytest.mark.parametrize("row", SHIPPED, ids=[f"{r[0]}-{r[1]}" for r in SHIPPED])
def test_shipped_bag_rows(row):
    bag, method, samples, w_final, w_hat_final, final_error = row[:6]
    name = bag.split("/")[-1]
    n, omega, i, v = _bag_last_second(name)
    assert int(samples) == n
    assert float(w_final) == pytest.approx(omega, abs=6e-5)  # printed with 4 decimals
    w_hat = float(w_hat_final)
    assert float(final_error) == pytest.approx(
        float(w_final) - w_hat, abs=6e-4 + 1e-2 * abs(float(final_error))
    )
    if method in UNBIASED:
        assert abs(w_hat - omega) < 1e-4 * abs(omega)
    else:
        assert w_hat == pytest.approx(_paper_fixed_point(i, v, _motor_of(name)), rel=1e-3)


@cache
def _simulated(name: str):
    from records import simulated
    from sensorless_speed.params import DriveParams
    from sensorless_speed.scenarios import make_scenario

    s = simulated(make_scenario(name), MotorParams(), DriveParams(), sample_rate=1000.0)
    last = s.t >= s.t[-1] - 1.0
    return s.t.shape[0], float(np.mean(s.omega[last])), s.i_ab[last], s.v_ab[last]


REPRODUCED = _table("| scenario | method | samples |")


@pytest.mark.parametrize("row", REPRODUCED, ids=[f"{r[0]}-{r[1]}" for r in REPRODUCED])
def test_reproduction_rows(row):
    scenario, method, samples, w_final, w_hat_final = row[:5]
    n, omega, i, v = _simulated(scenario)
    assert int(samples) == n
    assert float(w_final) == pytest.approx(omega, abs=6e-5)
    w_hat = float(w_hat_final)
    if method in UNBIASED:
        # the noisy scenario: flux_pll integrates the noise (1.4e-4 measured)
        bound = 5e-4 if scenario == "paper_noise" else 1e-4
        assert abs(w_hat - omega) < bound * abs(omega)
    else:
        assert w_hat == pytest.approx(_paper_fixed_point(i, v, MotorParams()), rel=1e-3)


COMPARED = _table("| case | method | final error [rad/s] |")
#: Cases with a known lag or transient in their last second: the bound there.
TRANSIENT = {
    "slow_ramp": 5e-3,
    "fast_ramp": 2e-2,
    "foc_reversal": 1e-2,
    "foc_ramp_load": 5e-3,
    # the last second holds the 3-pu/s ramp through zero and its end
    "foc_ramps_ipm": 1e-2,
    # the last second holds two torque steps at 0.1 pu (0 -> 0.6 -> 0 pu): the parameter-free
    # methods' transients there (docs/tracking.md; 1.2 % and 2.2 % measured)
    "foc_traction": 3e-2,
}
#: Cases whose last second is no steady state (a ramp through zero; the 1.2-s robot run
#: holds its load and speed steps): the paper methods' fixed point (33) does not apply
#: there: their rows are printed for comparison, with nothing independent to check them
#: against (``paper`` at k = 20 has not even followed the reversal: a wrong sign).
NOT_STEADY = ("foc_ramps_ipm", "foc_robot_joint", "foc_robot_joint_offsets", "foc_traction")
#: Cases where flux_pll, given the true model, loses the rotor (docs/tracking.md: the
#: traction motor's L_q i is of the size of lambda_m after a torque step).
FLUX_PLL_LOST = ("foc_traction",)
#: flux_pll on the Table 1 motor with offsets (its rejection learns above 200 rad/s
#: electrical, this case is below; the other offset cases have the FOC bound).
FLUX_PLL_OFFSETS = 0.1
#: Offsets below 200 rad/s electrical are not learnt (the Table 1 motor at 20-30 rad/s):
#: the frequency methods' bound there.
UNLEARNT_OFFSETS = {"foc_idle_load_step_pwm_offsets": 0.05}


def _compare_case(case: str):
    from records import simulated
    from sensorless_speed.cases import cases

    sc, drive, est_motor, plant, rate, seed = cases(ROOT / "config")[case]
    s = simulated(sc, plant, drive, sample_rate=rate, seed=seed)
    last = s.t >= s.t[-1] - 1.0
    return float(np.mean(s.omega[last])), s.i_ab[last], s.v_ab[last], est_motor


_compare_case = cache(_compare_case)


@pytest.mark.parametrize("row", COMPARED, ids=[f"{r[0]}-{r[1]}" for r in COMPARED])
def test_comparison_rows(row):
    case, method, final_error, relative = row[:4]
    # a variant row ("flux_pll, u_dt 4.32 V": given the inverter's dead-time voltage) is
    # held to its method's bounds
    method = method.split(",")[0]
    err, rel = float(final_error), float(relative)
    if case.startswith("bag "):
        _, omega, i, v = _bag_last_second(case[4:])
        motor = _motor_of(case[4:])
    else:
        omega, i, v, motor = _compare_case(case)
    assert rel == pytest.approx(abs(err) / abs(omega), rel=0.06, abs=1e-12)
    if method == "flux_pll" and (
        case.startswith(("R_", "L_", "lambda_m_")) or case in FLUX_PLL_LOST
    ):
        # flux_pll needs the true R, L, lambda_m: with a wrong one it may lose lock
        # (the losses quoted in the text are these rows), and it loses a strongly salient
        # motor after a torque step; nothing to check it against
        return
    if method in UNBIASED:
        # the FOC cases: the 0.1 % of the last second that issue 10 set as target
        bound = TRANSIENT.get(case, 1e-3 if case.startswith("foc_") else 1e-4)
        if method == "flux_pll" and case in UNLEARNT_OFFSETS:
            bound = FLUX_PLL_OFFSETS
        bound = UNLEARNT_OFFSETS.get(case, bound) if method != "flux_pll" else bound
        assert abs(err) < bound * abs(omega), (case, method)
    elif case in NOT_STEADY:
        return
    elif case.startswith("foc_") and method == "paper":
        # k = 20 in regressor units is slow under FOC (0.2/s on the Table 1 motor):
        # not converged within these 3.5 s (the converged fixed point is tested in
        # test/unit/test_excitation.py); only on its way from omega0 = 0 to it
        # (on the 2-mWb robot motor it has not moved from 0: k phi^2 is tiny there)
        fixed = _paper_fixed_point(i, v, motor)
        w_hat = omega - err
        assert -0.01 * abs(omega) <= w_hat <= 1.1 * max(abs(fixed), abs(omega)), (case, method)
    elif case.startswith("foc_"):  # paper_rls: converged within its 50 ms memory
        expected = omega - _paper_fixed_point(i, v, motor)
        assert err == pytest.approx(expected, abs=2e-2 * abs(omega)), (case, method)
    else:
        expected = omega - _paper_fixed_point(i, v, motor)
        assert err == pytest.approx(expected, rel=2e-3, abs=1e-3 * abs(omega)), (case, method)


def test_the_tables_are_there():
    assert len(SHIPPED) == 25 and len(REPRODUCED) >= 12 and len(COMPARED) >= 100
    assert re.search(r"paper_step \| paper \| 260001", README)
