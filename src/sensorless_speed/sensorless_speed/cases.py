"""The suite's case catalogue: generated cases and the FOC cases of config/, with the
windows their errors are read in.

Cases beyond the paper's three (simulated at 1 kHz, Table 1 motor, open-loop drive):
matched voltage (A0 = 24.5 V at xi0 = 60 rad/s), a load-torque step, slow and fast
speed ramps, low speed (2 % of the paper's), and estimator parameter mismatch
(R x0.5/x1.5, L x0.8/x1.2, lambda_m x0.9/x1.1; the motor keeps the true values).
FOC cases (sensored field-oriented control) come from their params files
(``config/foc_*.yaml``: plant, drive, scenario and estimator settings), the Table 1
motor's also with PWM and 2 us dead time, the salient motor's also with a ZOH
converter instead of PWM. speed_compare runs them all; the tests take them from here.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from .config import load_params_file
from .params import DriveParams, MotorParams
from .scenarios import Scenario, constant, random_steps, scenario_from_mapping

BASE = constant(xi0=60.0, duration=20.0)


TRUE = MotorParams()


#: FOC cases: name -> (params file in config/, drive overrides)
FOC_CASES = {
    "foc_idle_load_step": ("foc_idle_load_step", {}),
    "foc_idle_load_step_pwm": ("foc_idle_load_step", {"converter": "pwm", "dead_time": 2e-6}),
    "foc_idle_load_step_ipm": ("foc_idle_load_step_ipm", {}),
    "foc_idle_load_step_ipm_zoh": (
        "foc_idle_load_step_ipm",
        {"converter": "zoh", "dead_time": 0.0},
    ),
    "foc_reversal": ("foc_reversal", {}),
    "foc_ramp_load": ("foc_ramp_load", {}),
    # issue 20: sensor offsets (1 % of the ADC range) and 2 % gain mismatch, ramps of
    # 2 and 3 pu/s (the second through zero), a robot-joint motor at 20 kHz
    "foc_idle_load_step_ipm_offsets": (
        "foc_idle_load_step_ipm",
        {"current_offset_a": 0.2, "current_offset_b": -0.12, "current_gain_b": 1.02},
    ),
    "foc_idle_load_step_pwm_offsets": (
        "foc_idle_load_step",
        {
            "converter": "pwm",
            "dead_time": 2e-6,
            "current_offset_a": 0.1,
            "current_offset_b": 0.15,
            "current_gain_b": 0.98,
        },
    ),
    "foc_ramps_ipm": ("foc_ramps_ipm", {}),
    "foc_robot_joint": ("foc_robot_joint", {}),
    # issue 39: a synchronous reluctance motor (no magnet), for the parameter-free methods
    "foc_synrm": ("foc_synrm", {}),
    # a second reluctance motor, held out (Malekian et al. 2008)
    "foc_synrm_small": ("foc_synrm_small", {}),
    # a traction-class IPMSM on a dynamometer: ramp corners, torque steps and ramps,
    # idle at 0.1 pu under dead time as large as the back-EMF
    "foc_traction": ("foc_traction", {}),
    "foc_robot_joint_offsets": (
        "foc_robot_joint",
        {"current_offset_a": 0.5, "current_offset_b": -0.3, "current_gain_b": 0.98},
    ),
}


def foc_case(config: Path, drive_overrides: dict) -> tuple:
    """(scenario, drive, estimator motor, plant motor, sample rate, seed) of a FOC params file."""
    sim = load_params_file(config, "motor_sim")
    est_motor = MotorParams.from_mapping(load_params_file(config, "speed_estimator").get("motor"))
    drive = DriveParams.from_mapping({**sim.get("drive", {}), **drive_overrides})
    return (
        scenario_from_mapping(sim.get("scenario")),
        drive,
        est_motor,
        MotorParams.from_mapping(sim.get("motor")),
        float(sim.get("sample_rate", 4000.0)),
        int(sim.get("seed", 0)),
    )


#: Drives the identification was not developed on: (current loop, speed loop, inertia)
#: scales of the IPM's drive; the current loop's x2 exceeds what 4 kHz allows (at most
#: half the sample rate in rad/s), hence x1.5 with the speed loop's x2.
UNKNOWN_DRIVES = ((0.5, 0.5, 1.0), (1.5, 2.0, 1.0), (1.0, 1.0, 3.0), (1.0, 2.0, 0.3))


def unknown_drive_case(
    config: Path,
    seed: int,
    current_scale: float = 1.0,
    speed_scale: float = 1.0,
    inertia_scale: float = 1.0,
) -> tuple[MotorParams, DriveParams, Scenario, float]:
    """The motor and drive of a FOC params file with other controller bandwidths and
    inertia, under reference and load steps at random times (:func:`random_steps`):
    (motor, drive, scenario, sample rate [Hz])."""
    sim = load_params_file(config, "motor_sim")
    m = dict(sim["motor"])
    m["j"] = m.get("j", MotorParams().j) * inertia_scale
    d = dict(sim["drive"])
    d["current_bandwidth"] = d.get("current_bandwidth", DriveParams().current_bandwidth)
    d["speed_bandwidth"] = d.get("speed_bandwidth", DriveParams().speed_bandwidth)
    d["current_bandwidth"] *= current_scale
    d["speed_bandwidth"] *= speed_scale
    motor, drive = MotorParams.from_mapping(m), DriveParams.from_mapping(d)
    return motor, drive, random_steps(seed), float(sim["sample_rate"])


def cases(config_dir: Path = Path("config")) -> dict[str, tuple]:
    """name -> (scenario, drive, estimator motor, plant motor, sample rate, seed)."""
    out = {
        "matched_voltage": (BASE, DriveParams(A0=24.5), TRUE),
        "load_step": (
            replace(BASE, load_step_time=10.0, load_step_tau=0.5),
            DriveParams(),
            TRUE,
        ),
        "slow_ramp": (
            replace(BASE, duration=40.0, ramp_start=5.0, ramp_stop=35.0, ramp_rate=0.2),
            DriveParams(),
            TRUE,
        ),
        "fast_ramp": (
            replace(BASE, duration=15.0, ramp_start=5.0, ramp_stop=8.0, ramp_rate=5.0),
            DriveParams(),
            TRUE,
        ),
        "low_speed": (replace(BASE, xi0=1.2, duration=40.0), DriveParams(A0=2.0), TRUE),
    }
    for name, factor in (
        ("R", 0.5),
        ("R", 1.5),
        ("L", 0.8),
        ("L", 1.2),
        ("lambda_m", 0.9),
        ("lambda_m", 1.1),
    ):
        m = replace(TRUE, **{name: getattr(TRUE, name) * factor})
        out[f"{name}_x{factor:g}"] = (BASE, DriveParams(), m)
    out = {k: (*v, TRUE, 1000.0, 0) for k, v in out.items()}
    for name, (cfg, overrides) in FOC_CASES.items():
        path = config_dir / f"{cfg}.yaml"
        if path.is_file():
            out[name] = foc_case(path, overrides)
    return out


#: Windows of the FOC idle/load/speed-step cases: after start-up convergence,
#: the idle period, and from 0.5 s after the load step (1 s) and the speed step (2 s).
FOC_WINDOWS = (("idle", 0.5, 1.0), ("after load step", 1.5, 2.0), ("after speed step", 2.5, None))


#: Windows per case (label, start [s], end [s] or None) and the speed floor [rad/s]
#: below which errors are relative to the floor (ramps through zero).
CASE_WINDOWS = {
    "foc_idle_load_step": (FOC_WINDOWS, 0.0),
    "foc_idle_load_step_pwm": (FOC_WINDOWS, 0.0),
    "foc_idle_load_step_ipm": (FOC_WINDOWS, 0.0),
    "foc_idle_load_step_ipm_zoh": (FOC_WINDOWS, 0.0),
    "foc_idle_load_step_ipm_offsets": (FOC_WINDOWS, 0.0),
    "foc_idle_load_step_pwm_offsets": (FOC_WINDOWS, 0.0),
    "foc_synrm": (FOC_WINDOWS, 0.0),
    "foc_synrm_small": (FOC_WINDOWS, 0.0),
    # 0.2 s after each ramp starts and ends; 1 pu = 157.1 rad/s, floor 0.1 pu
    "foc_ramps_ipm": (
        (
            ("ramp 2 pu/s", 0.5, 0.7),
            ("hold 0.9 pu", 0.9, 1.2),
            ("ramp 3 pu/s through 0", 1.4, 1.6667),
            ("hold -0.5 pu", 1.8667, None),
        ),
        15.71,
    ),
    # idle 0.2-0.5 s after the command; from 15 ms after the load step (0.5 s) and
    # the speed step (0.8 s), i.e. while the speed controller recovers
    "foc_robot_joint": (
        (
            ("idle", 0.2, 0.5),
            ("load recovery", 0.515, 0.8),
            ("speed step recovery", 0.815, 1.0),
            ("steady", 1.0, None),
        ),
        0.0,
    ),
}

#: Windows of the traction bench (config/foc_traction.yaml; 1 pu = 314.16 rad/s, floor
#: 0.1 pu): from 20 ms and from 100 ms after each torque step and ramp corner, the
#: ramps from 0.2 s after they start, the torque ramp and the idles.
TRACTION_WINDOWS = (
    ("idle 0.2 pu", 0.15, 0.3),
    ("step 0.2 pu +20 ms", 0.32, 0.4),
    ("step 0.2 pu +100 ms", 0.4, 0.7),
    ("ramp 1 pu/s", 0.9, 1.5),
    ("corner 1 pu +20 ms", 1.52, 1.6),
    ("corner 1 pu +100 ms", 1.6, 1.8),
    ("ramp -3 pu/s", 1.9, 2.1),
    ("corner 0.1 pu +20 ms", 2.12, 2.2),
    ("corner 0.1 pu +100 ms", 2.2, 2.4),
    ("torque ramp 0.1 pu", 2.4, 2.9),
    ("idle 0.1 pu", 3.0, 3.4),
    ("step 0.1 pu +20 ms", 3.42, 3.5),
    ("step 0.1 pu +100 ms", 3.5, 3.8),
    ("step down 0.1 pu +20 ms", 3.82, 3.9),
    ("step down 0.1 pu +100 ms", 3.9, None),
)
CASE_WINDOWS["foc_traction"] = (TRACTION_WINDOWS, 31.42)

CASE_WINDOWS["foc_robot_joint_offsets"] = CASE_WINDOWS["foc_robot_joint"]
