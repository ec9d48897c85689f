# FOC scenario foc_ramp_load on the Table 1 motor: speed ramp 5 -> 30 rad/s from
# 0.5 s to 2.5 s while the load ramps from 0 to 1 N m. FOC at 4 kHz, ZOH.
motor_sim:
  ros__parameters:
    motor: {L: 0.0034, R: 0.47, j: 0.0016, n_p: 3, lambda_m: 0.4, f: 0.001, tau_l: 0.0}
    drive: {mode: foc, u_dc: 150.0, i_max: 20.0, converter: zoh, current_noise_std: 0.005}
    scenario:
      name: foc_ramp_load
      duration: 3.5
      speed_times: [0.0, 0.5, 2.5]
      speed_values: [5.0, 5.0, 30.0]
      load_times: [0.0, 0.5, 2.5]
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
