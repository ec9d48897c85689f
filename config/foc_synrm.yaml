# FOC scenario foc_idle_load_step on a synchronous reluctance motor (no magnet): the
# 6.7-kW SyRM of motulator's examples (Aalto University): n_p 2, R_s 0.54 ohm,
# L_d 41.5 mH, L_q 6.2 mH, psi_f 0, J 0.015 kg m^2, 15.5 A and 20.1 N m rated,
# u_dc 540 V, amplitude-invariant space vectors. A 5-A magnetizing current at light
# load (MTPA above it). Accelerate to 100 rad/s (0.3 pu), idle, 10 N m at 1 s,
# 166 rad/s (0.5 pu) at 2 s. FOC at 4 kHz with carrier-comparison PWM, 2 us dead
# time, current noise and a 12-bit ADC over +-40 A. The estimator is given the motor
# (no magnet: the model-based methods refuse it; the parameter-free ones read only n_p,
# their claim).
motor_sim:
  ros__parameters:
    motor: {R: 0.54, L_d: 0.0415, L_q: 0.0062, lambda_m: 0.0, n_p: 2, j: 0.015, f: 0.0,
            tau_l: 0.0, scaling: amplitude_invariant}
    drive: {mode: foc, u_dc: 540.0, i_max: 22.0, current_bandwidth: 1256.6, speed_bandwidth: 25.13,
            converter: pwm, dead_time: 2.0e-6, current_noise_std: 0.01, current_lsb: 0.01953,
            magnetizing_current: 5.0}
    scenario:
      name: foc_idle_load_step
      duration: 3.5
      speed_times: [0.0, 2.0, 2.0]
      speed_values: [100.0, 100.0, 166.0]
      load_times: [0.0, 1.0, 1.0]
      load_values: [0.0, 0.0, 10.0]
    sample_rate: 4000.0
    batch_size: 20
    real_time_factor: 1.0
    seed: 0

speed_estimator:
  ros__parameters:
    motor: {R: 0.54, L_d: 0.0415, L_q: 0.0062, lambda_m: 0.0, n_p: 2, scaling: amplitude_invariant}
    # the simulator records the voltage it holds over the period after the stamp
    estimator: {method: frequency, omega0: 0.0, voltage_delay: 0.000125}
