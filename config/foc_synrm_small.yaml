# FOC scenario foc_idle_load_step on a second synchronous reluctance motor (no magnet),
# held out from the suite's development: the SynRM of Malekian, Sharif and Milimonfared,
# Proc. IEEE AMC 2008 (DOI 10.1109/AMC.2008.4516099; gym-electric-motor's default SynRM):
# n_p 4, R_s 0.57 ohm, L_d 10.1 mH, L_q 4.1 mH, psi_f 0, J 0.8 mkg m^2, 10 A and 3000 rpm
# nominal, 18 A limit, amplitude-invariant space vectors. A 3-A magnetizing current at
# light load (MTPA above it). Accelerate to 94.2 rad/s (0.3 pu), idle, 0.9 N m (half the
# torque at 10 A on MTPA) at 1 s, 157.1 rad/s (0.5 pu) at 2 s. FOC at 8 kHz with
# carrier-comparison PWM, 1 us dead time, current noise and a 12-bit ADC over +-18 A,
# u_dc 140 V. The estimator is given the motor (no magnet: the model-based methods refuse it;
# the parameter-free ones read only n_p).
motor_sim:
  ros__parameters:
    motor: {R: 0.57, L_d: 0.0101, L_q: 0.0041, lambda_m: 0.0, n_p: 4, j: 0.0008, f: 0.0,
            tau_l: 0.0, scaling: amplitude_invariant}
    drive: {mode: foc, u_dc: 140.0, i_max: 18.0, current_bandwidth: 2513.3, speed_bandwidth: 25.13,
            converter: pwm, dead_time: 1.0e-6, current_noise_std: 0.01, current_lsb: 0.008789,
            magnetizing_current: 3.0}
    scenario:
      name: foc_idle_load_step
      duration: 3.5
      speed_times: [0.0, 2.0, 2.0]
      speed_values: [94.2, 94.2, 157.1]
      load_times: [0.0, 1.0, 1.0]
      load_values: [0.0, 0.0, 0.9]
    sample_rate: 8000.0
    batch_size: 40
    real_time_factor: 1.0
    seed: 0

speed_estimator:
  ros__parameters:
    motor: {R: 0.57, L_d: 0.0101, L_q: 0.0041, lambda_m: 0.0, n_p: 4, scaling: amplitude_invariant}
    # the simulator records the voltage it holds over the period after the stamp
    estimator: {method: frequency, omega0: 0.0, voltage_delay: 6.25e-05}
