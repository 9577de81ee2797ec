# A circle for the payload (issue 13): radius 2 m, 16 s per lap, counter-clockwise, climbing
# 0.5 m during the 4 s start, yaw along the path (one turn per lap). Every section not given
# here is the default, which is the scenario of config/paper.yaml (section 5.1, disturbances
# on, controller `robust`).
#   ros2_ws/cbf run cbf_reference --config config/circle.yaml
run:
  duration: 36.0          # ours: the 4 s start and two laps [s]
  window_start: 5.0       # ours: RMS/max tracking errors after the start [s]

trajectory:
  type: circle
  radius: 2.0             # ours: [m]; centripetal acceleration 0.31 m/s^2
  period: 16.0            # ours: one lap [s]
  direction: ccw          # ours: ccw | cw seen from above
  height: 0.5             # ours: climb above origin during the start [m]
  origin: [0.0, 0.0, 0.0] # ours: where the circle starts (the payload's initial position) [m]
  yaw_mode: along         # ours: along | fixed
  initial_yaw: 0.0        # ours: [rad]
  blend_time: 4.0         # ours: [s]
  feasibility: refuse     # ours: refuse | time_scale
