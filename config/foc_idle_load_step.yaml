# FOC scenario foc_idle_load_step on the paper's Table 1 motor (FAST1M6030):
# speed step to 20 rad/s, idle at almost zero current (friction only), load step
# to 1 N m at 1 s, speed step to 30 rad/s at 2 s. Sensored FOC at 4 kHz, ZOH
# converter with the one-period computational delay, 150 V dc bus.
motor_sim:
  ros__parameters:
    motor: {L: 0.0034, R: 0.47, j: 0.0016, n_p: 3, lambda_m: 0.4, f: 0.001, tau_l: 0.0}
    drive: {mode: foc, u_dc: 150.0, i_max: 20.0, current_bandwidth: 1256.6, speed_bandwidth: 62.83,
            converter: zoh, current_noise_std: 0.005, current_lsb: 0.001}
    scenario:
      name: foc_idle_load_step
      duration: 3.5
      speed_times: [0.0, 2.0, 2.0]
      speed_values: [20.0, 20.0, 30.0]
      load_times: [0.0, 1.0, 1.0]
      load_values: [0.0, 0.0, 1.0]
    sample_rate: 4000.0
    batch_size: 20
    real_time_factor: 1.0
    seed: 0

speed_estimator:
  ros__parameters:
    motor: {L: 0.0034, R: 0.47, lambda_m: 0.4, n_p: 3}
    # the simulator records the voltage it holds over the period after the stamp
    estimator: {method: frequency, omega0: 0.0, voltage_delay: 0.000125}
