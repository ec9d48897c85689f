# A robot-joint motor under FOC at 20 kHz: the MIT Mini Cheetah actuator's motor
# (a modified T-Motor U8), parameters as in Ben Katz's motor-control firmware
# (motor_config.h of the Mini Cheetah motor driver, 2017-2018: R_PHASE 0.105 ohm,
# L_D = L_Q = 30 uH, NPP 21 pole pairs, KT 0.07 N m per peak phase amp, so
# lambda_m = KT / (1.5 NPP) = 2.22 mWb, amplitude-invariant). The rotor inertia
# (6e-5 kg m^2) is assumed (not in that file). 24 V bus, 40 A limit, current loop
# 1 kHz, speed loop 40 Hz. 100 rad/s from 0 s, idle (friction only) until a load
# step of 0.5 N m at 0.5 s, speed step to 150 rad/s at 0.8 s. PWM with 0.2 us
# dead time, current noise 30 mA and a 12-bit ADC over +-50 A.
motor_sim:
  ros__parameters:
    motor: {R: 0.105, L: 3.0e-5, lambda_m: 0.002222, n_p: 21, j: 6.0e-5, f: 1.0e-5,
            tau_l: 0.0, scaling: amplitude_invariant}
    drive: {mode: foc, u_dc: 24.0, i_max: 40.0, current_bandwidth: 6283.0, speed_bandwidth: 251.3,
            converter: pwm, dead_time: 2.0e-7, current_noise_std: 0.03, current_lsb: 0.02441}
    scenario:
      name: foc_idle_load_step
      duration: 1.2
      speed_times: [0.0, 0.8, 0.8]
      speed_values: [100.0, 100.0, 150.0]
      load_times: [0.0, 0.5, 0.5]
      load_values: [0.0, 0.0, 0.5]
    sample_rate: 20000.0
    batch_size: 100
    real_time_factor: 1.0
    seed: 0

speed_estimator:
  ros__parameters:
    motor: {R: 0.105, L: 3.0e-5, lambda_m: 0.002222, n_p: 21, scaling: amplitude_invariant}
    # the simulator records the voltage it holds over the period after the stamp
    estimator: {method: frequency, omega0: 0.0, voltage_delay: 2.5e-05}
