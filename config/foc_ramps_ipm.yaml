# FOC speed ramps on the salient 2.2-kW IPM (motulator's example motor, see
# foc_idle_load_step_ipm.yaml): 1 pu = 157.1 rad/s (75 Hz, n_p 3). 0.1 pu until
# 0.3 s, ramp at 2 pu/s to 0.9 pu (0.3-0.7 s), hold, ramp at 3 pu/s through zero to
# -0.5 pu (1.2-1.667 s), hold; 0.3 pu load (4.2 N m) all along. FOC at 4 kHz with
# carrier-comparison PWM, 2 us dead time, current noise and a 12-bit ADC over +-20 A.
motor_sim:
  ros__parameters:
    motor: {R: 3.6, L_d: 0.036, L_q: 0.051, lambda_m: 0.545, n_p: 3, j: 0.015, f: 0.0,
            tau_l: 0.0, scaling: amplitude_invariant}
    drive: {mode: foc, u_dc: 540.0, i_max: 9.0, current_bandwidth: 1256.6, speed_bandwidth: 62.83,
            converter: pwm, dead_time: 2.0e-6, current_noise_std: 0.005, current_lsb: 0.009766}
    scenario:
      name: foc_ramp_load
      duration: 2.2
      speed_times: [0.0, 0.3, 0.7, 1.2, 1.6667]
      speed_values: [15.71, 15.71, 141.4, 141.4, -78.54]
      load_times: [0.0]
      load_values: [4.2]
    sample_rate: 4000.0
    batch_size: 20
    real_time_factor: 1.0
    seed: 0

speed_estimator:
  ros__parameters:
    motor: {R: 3.6, L_d: 0.036, L_q: 0.051, lambda_m: 0.545, n_p: 3, scaling: amplitude_invariant}
    # the simulator records the voltage it holds over the period after the stamp
    estimator: {method: frequency, omega0: 0.0, voltage_delay: 0.000125}
