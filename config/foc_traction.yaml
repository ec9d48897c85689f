# Test bench of a traction-class interior PMSM: the automotive IPMSM of Brosch, Hanke,
# Wallscheid and Boecker, IEEE Trans. Power Electron. 36(1), 2021 (DOI
# 10.1109/TPEL.2020.3006779; also Hanke, Wallscheid, Boecker, IEMDC 2019, DOI
# 10.1109/IEMDC.2019.8785122), as gym-electric-motor's default PMSM: n_p 3, R_s 18 mOhm,
# L_d 0.37 mH, L_q 1.2 mH (L_q/L_d 3.2), psi_p 66 mVs, 240 A and 3000 rpm nominal, 400 A
# limit, 300 V DC link, amplitude-invariant space vectors. The speed is imposed by a
# dynamometer (1 pu = 3000 rpm = 314.16 rad/s), the drive controls the current
# magnitude on MTPA (0.6 pu = 144 A): idle at 0.2 pu, torque step 0 -> 0.6 pu at 0.3 s,
# ramp 0.2 -> 1 pu at 1 pu/s (0.7-1.5 s) under load, ramp down to 0.1 pu at -3 pu/s
# (1.8-2.1 s), torque ramp 0.6 -> 0 pu over 0.5 s at 0.1 pu (2.4-2.9 s), idle at 0.1 pu
# under dead time, torque step 0 -> 0.6 pu at 3.4 s and back at 3.8 s. FOC at 10 kHz with
# carrier-comparison PWM, 2 us dead time (2 % of the period: 6 V a phase, as large as the
# back-EMF at 0.1 pu), current noise 0.1 % of 400 A and a 12-bit ADC over +-400 A. The
# estimator is given the true model (the parameter-free methods read only n_p of it).
motor_sim:
  ros__parameters:
    motor: {R: 0.018, L_d: 0.00037, L_q: 0.0012, lambda_m: 0.066, n_p: 3, j: 0.03883, f: 0.0,
            tau_l: 0.0, scaling: amplitude_invariant}
    drive: {mode: foc, u_dc: 300.0, i_max: 400.0, current_bandwidth: 3141.6,
            speed_bandwidth: 50.0, converter: pwm, dead_time: 2.0e-6, current_noise_std: 0.4,
            current_lsb: 0.1953, anti_windup: realizable}
    scenario:
      name: foc_dynamometer
      duration: 4.2
      speed_times: [0.0, 0.7, 1.5, 1.8, 2.1]
      speed_values: [62.83, 62.83, 314.16, 314.16, 31.42]
      current_times: [0.0, 0.3, 0.3, 2.4, 2.9, 3.4, 3.4, 3.8, 3.8]
      current_values: [0.0, 0.0, 144.0, 144.0, 0.0, 0.0, 144.0, 144.0, 0.0]
    sample_rate: 10000.0
    batch_size: 50
    real_time_factor: 1.0
    seed: 0

speed_estimator:
  ros__parameters:
    motor: {R: 0.018, L_d: 0.00037, L_q: 0.0012, lambda_m: 0.066, n_p: 3,
            scaling: amplitude_invariant}
    # the simulator records the voltage it holds over the period after the stamp
    estimator: {method: frequency, omega0: 0.0, voltage_delay: 5e-05}
