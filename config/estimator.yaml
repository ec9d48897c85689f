# speed_estimator defaults. The paper's methods use only L, lambda_m and n_p
# (R and j are unknown by design); flux_pll also needs R.
speed_estimator:
  ros__parameters:
    motor: {L: 0.0034, lambda_m: 0.4, n_p: 3, R: 0.47}
    estimator:
      method: paper          # paper | frequency | paper_rls | frequency_rls | flux_pll
      gain: 0.0              # k of (34) (0: 20); frequency methods, flux_pll: bandwidth [1/s], 0 = from the signals
      filter_T: 0.01         # longest T of the positive-sequence filter [s] (frequency)
      offset_tau: 0.1        # longest memory of the sensor-offset estimates [s] (20 el. rad below it)
      noise_budget: 1.0e-4   # relative RMS noise the automatic bandwidth allows
      min_bandwidth: 2.0     # lowest automatic bandwidth [1/s]
      omega0: 0.0            # initial estimate [rad/s]
      min_snr: 3.0           # excited: amplitude > min_snr x the signal's own noise RMS
      noise_tau: 0.1         # time constant of the noise estimate [s]
      min_current: 1.0e-6    # resolution floor of the current noise RMS [A]
      min_voltage: 1.0e-6    # resolution floor of the voltage noise RMS [V]
      variance_tau: 1.0      # time constant of the reported variance [s]
      forgetting_tau: 0.0    # memory of the RLS methods [s] (0: 1/gain, 2/bandwidth)
      rls_prior: 1.0e-6      # weight of omega0 as prior information, in samples (RLS)
      observer_rate: 500.0   # gamma lambda_m^2 of the flux observer [1/s] (flux_pll; at most 3 |omega_e|)
      pll_bandwidth: 0.0     # PLL natural frequency [rad/s] (flux_pll; 0: a quarter of the electrical speed, raised by the acceleration)
      dead_time_voltage: 0.0 # inverter dead-time voltage [V] flux_pll takes out (0: none; motor_identify finds it)
    publish_regression: false
    diagnostics_period: 1.0  # [s]
    stale_timeout: 2.0       # [s] without input -> STALE
    pair_buffer: 1000        # unpaired samples kept per stream
    qos_depth: 1000
    process_period: 0.02     # [s] fallback processing of waiting pairs
    max_group: 256           # messages taken per wake-up
    reset_jump: 0.5          # [s] stamps jumping back further reset the estimator
    residual_warn: 0.05      # relative residual above which diagnostics WARN
    excitation_warn: 0.5     # share of excited samples below which diagnostics WARN
