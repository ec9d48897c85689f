# Matched voltage: A0 = 24.5 V close to lambda_m * xi0 = 24 V at xi0 = 60 rad/s,
# where the paper's step (30) nearly holds (voltage almost along the back-EMF).
motor_sim:
  ros__parameters:
    motor: {L: 0.0034, R: 0.47, j: 0.0016, n_p: 3, lambda_m: 0.4, f: 0.001, tau_l: 0.01}
    drive: {A0: 24.5, lambda1: 2.0, lambda2: 5.0}
    scenario: {name: constant, duration: 60.0, xi0: 60.0}
    sample_rate: 1000.0
    batch_size: 1
    real_time_factor: 1.0
    seed: 0

speed_estimator:
  ros__parameters:
    motor: {L: 0.0034, lambda_m: 0.4, n_p: 3}
    estimator: {method: paper, gain: 20.0, filter_T: 0.01, omega0: 0.0}
