# FOC on a saturating salient motor: the 2.2-kW interior PMSM of foc_idle_load_step_ipm
# (motulator's: n_p 3, R_s 3.6 ohm, L_d 36 mH, L_q 51 mH, psi_f 0.545 Wb) with its q axis
# saturating to 70 % of L_q at 9 A (Hinkkanen et al., IEEE TIA 53(3), 2017's q-axis
# model, T = 1: sensorless_speed.saturation); the drive keeps the unsaturated L_q.
# Idle, two load steps (5 and 10 N m at 1 s and 2 s), a speed step at 3 s. FOC at 4 kHz
# with carrier-comparison PWM, 2 us dead time, current noise and a 12-bit ADC over +-20 A.
motor_sim:
  ros__parameters:
    motor: {R: 3.6, L_d: 0.036, L_q: 0.051, lambda_m: 0.545, n_p: 3, j: 0.015, f: 0.0,
            tau_l: 0.0, scaling: amplitude_invariant, saturation_current: 9.0,
            saturation_ratio: 0.7}
    drive: {mode: foc, u_dc: 540.0, i_max: 9.0, current_bandwidth: 1256.6, speed_bandwidth: 25.13,
            converter: pwm, dead_time: 2.0e-6, current_noise_std: 0.005, current_lsb: 0.009766}
    scenario:
      name: foc_idle_load_step
      duration: 4.5
      speed_times: [0.0, 3.0, 3.0]
      speed_values: [78.5, 78.5, 125.7]
      load_times: [0.0, 1.0, 1.0, 2.0, 2.0]
      load_values: [0.0, 0.0, 5.0, 5.0, 10.0]
    sample_rate: 4000.0
    batch_size: 20
    real_time_factor: 1.0
    seed: 0

speed_estimator:
  ros__parameters:
    motor: {R: 3.6, L_d: 0.036, L_q: 0.051, lambda_m: 0.545, n_p: 3, scaling: amplitude_invariant}
    # the simulator records the voltage it holds over the period after the stamp
    estimator: {method: frequency, omega0: 0.0, voltage_delay: 0.000125}
