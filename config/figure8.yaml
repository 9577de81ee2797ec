# A figure eight for the payload (issue 13): 6 m x 3 m, 16 s per lap, yaw along the path,
# entered from rest over 4 s. Every section not given here is the default, which is the
# scenario of config/paper.yaml (section 5.1: the same system, disturbances on, the default
# controller `robust`; tests/control/test_paths.py checks that they are equal).
#   ros2_ws/cbf run cbf_launch --config config/figure8.yaml
#   ros2_ws/cbf run cbf_reference --config config/figure8.yaml
run:
  duration: 36.0          # ours: the 4 s start and two laps [s]
  window_start: 5.0       # ours: RMS/max tracking errors after the start [s]

trajectory:
  type: figure8
  size: [6.0, 3.0]        # ours: extent [L_x, L_y] [m]: peak accelerations 0.46 / 0.93 m/s^2
  period: 16.0            # ours: one lap [s]
  height: 0.0             # ours: curve height above origin [m] (climbed during the start)
  origin: [0.0, 0.0, 0.0] # ours: where the curve starts (the payload's initial position) [m]
  yaw_mode: along         # ours: along (the tangent) | fixed (the constant `yaw`)
  initial_yaw: 0.0        # ours: yaw the start blends from [rad] (the payload's)
  blend_time: 4.0         # ours: smooth start from rest [s]
  feasibility: refuse     # ours: refuse | time_scale a path the team cannot fly
