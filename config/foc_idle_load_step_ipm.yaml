# FOC scenario foc_idle_load_step on a salient motor: the 2.2-kW interior PMSM of
# motulator's examples (Aalto University): n_p 3, R_s 3.6 ohm, L_d 36 mH, L_q 51 mH,
# psi_f 0.545 Wb, J 0.015 kg m^2, 14 N m rated, u_dc 540 V, amplitude-invariant
# space vectors. Accelerate to 78.5 rad/s, idle at almost zero current, half rated
# torque (7 N m) at 1 s, 125.7 rad/s at 2 s. FOC at 4 kHz with carrier-comparison
# PWM, 2 us dead time, current noise and a 12-bit ADC over +-20 A.
motor_sim:
  ros__parameters:
    motor: {R: 3.6, L_d: 0.036, L_q: 0.051, lambda_m: 0.545, n_p: 3, j: 0.015, f: 0.0,
            tau_l: 0.0, scaling: amplitude_invariant}
    drive: {mode: foc, u_dc: 540.0, i_max: 9.0, current_bandwidth: 1256.6, speed_bandwidth: 25.13,
            converter: pwm, dead_time: 2.0e-6, current_noise_std: 0.005, current_lsb: 0.009766}
    scenario:
      name: foc_idle_load_step
      duration: 3.5
      speed_times: [0.0, 2.0, 2.0]
      speed_values: [78.5, 78.5, 125.7]
      load_times: [0.0, 1.0, 1.0]
      load_values: [0.0, 0.0, 7.0]
    sample_rate: 4000.0
    batch_size: 20
    real_time_factor: 1.0
    seed: 0

speed_estimator:
  ros__parameters:
    motor: {R: 3.6, L_d: 0.036, L_q: 0.051, lambda_m: 0.545, n_p: 3, scaling: amplitude_invariant}
    # the simulator records the voltage it holds over the period after the stamp
    estimator: {method: frequency, omega0: 0.0, voltage_delay: 0.000125}
