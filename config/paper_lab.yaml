# The paper's scenario (section 5.1) flown on what a lab team measures: motion capture at 120 Hz,
# 10 ms old, 1 mm and 0.5 deg of noise, 1 % of the frames lost; motors that realise a force
# command with a 30 ms lag; the estimator node between the plant and the controllers; the CBF's
# measurement-robust margin on (docs/paper/measurement_robust_cbf.md).
base: paper.yaml            # everything not set here is config/paper.yaml's

sensors:
  enabled: true             # ours: the controllers read the estimator's team state
  rate: 120.0               # ours: frames per second [Hz]
  latency: 0.010            # ours: capture to delivery [s]
  position_noise: 0.001     # ours: [m], per axis
  attitude_noise: 0.0087266 # ours: 0.5 deg [rad], per axis
  dropout: 0.01             # ours: share of frames lost
  seed: 1                   # ours: the noise and the losses are seeded: a run is reproducible

actuators:
  lag: 0.030                # ours: first-order lag of the applied force [s]; the controllers do not know it

estimator:
  actuator_lag: 0.030       # ours: the estimator's model of the motors (the controllers do not know the lag)
  # ours: smoother filters than the defaults (the model, with the commands and the biases, carries
  # the motion; the CBF's row reacts to the noise of omega_i): RMS 1.7 cm instead of 4.9 cm
  payload_accel_noise: 0.01             # [m/s^2/sqrt(Hz)]
  payload_accel_bias_noise: 0.05        # [m/s^3/sqrt(Hz)]
  payload_angular_accel_noise: 0.05     # [rad/s^2/sqrt(Hz)]
  payload_angular_accel_bias_noise: 0.5 # [rad/s^3/sqrt(Hz)]
  uav_accel_noise: 0.01                 # [m/s^2/sqrt(Hz)]
  uav_accel_bias_noise: 0.05            # [m/s^3/sqrt(Hz)]

controller:
  cbf:
    robust:                 # the measurement-robust margin (docs/paper/measurement_robust_cbf.md)
      enabled: true         # ours
      eps_q: 0.002          # ours: |q_i - q_i^| the row is robust to: the estimate's RMS error on this profile [-]
      eps_omega: 0.02       # ours: |omega_i - omega_i^| [rad/s], likewise
      sample_period: 0.0    # ours: no sampled-data term: its worst case takes half the row's budget (see the doc)
      tension_max: 10.0     # ours: [N]
