# Scenario paper_step of the paper (section 4): motor_sim and speed_estimator settings.
# Motor: Table 1 (FAST1M6030). Drive amplitude A0 = 60 V. Estimator gain k = 20.0.
motor_sim:
  ros__parameters:
    motor: {L: 0.0034, R: 0.47, j: 0.0016, n_p: 3, lambda_m: 0.4, f: 0.001, tau_l: 0.01}
    drive: {A0: 60.0, lambda1: 2.0, lambda2: 5.0}
    scenario: {name: paper_step, duration: 260.0}
    sample_rate: 1000.0
    batch_size: 1
    real_time_factor: 1.0
    publish_clock: false
    seed: 0

speed_estimator:
  ros__parameters:
    motor: {L: 0.0034, lambda_m: 0.4, n_p: 3}
    estimator: {method: paper, gain: 20.0, filter_T: 0.01, omega0: 0.0}
