# FOC scenario foc_reversal on the Table 1 motor: 20 rad/s, ramp through zero to
# -20 rad/s between 1 s and 2 s under a light constant load (0.2 N m). FOC at 4 kHz, ZOH.
motor_sim:
  ros__parameters:
    motor: {L: 0.0034, R: 0.47, j: 0.0016, n_p: 3, lambda_m: 0.4, f: 0.001, tau_l: 0.0}
    drive: {mode: foc, u_dc: 150.0, i_max: 20.0, converter: zoh, current_noise_std: 0.005}
    scenario:
      name: foc_reversal
      duration: 3.0
      speed_times: [0.0, 1.0, 2.0]
      speed_values: [20.0, 20.0, -20.0]
      load_times: [0.0]
      load_values: [0.2]
    sample_rate: 4000.0
    batch_size: 20
    real_time_factor: 1.0
    seed: 0

speed_estimator:
  ros__parameters:
    motor: {L: 0.0034, R: 0.47, lambda_m: 0.4, n_p: 3}
    # the simulator records the voltage it holds over the period after the stamp
    estimator: {method: frequency, omega0: 0.0, voltage_delay: 0.000125}
