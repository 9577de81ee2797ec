# Six waypoints through a "building" (issue 13): in through a door on the ground floor, along a
# corridor, round a corner, up a stairwell by one metre, out at the far side; minimum-snap path,
# at rest at the first and the last waypoint, about 0.6 m/s between them. Every section not
# given here is the default, which is the scenario of config/paper.yaml (section 5.1,
# disturbances on, controller `robust`).
#   ros2_ws/cbf run cbf_reference --config config/waypoints.yaml
run:
  duration: 26.0          # ours: the path (about 21 s) and 5 s at rest at its end [s]
  window_start: 0.0       # ours: the path starts from rest: errors from t = 0

trajectory:
  type: waypoints
  waypoints:              # ours: [x, y, z] [m; world]
    - [0.0, 0.0, 0.0]     #   outside the door (the payload's initial position)
    - [2.0, 0.0, 0.0]     #   through the door
    - [3.0, 1.5, 0.0]     #   along the corridor, round the corner
    - [3.0, 3.0, 0.5]     #   up the stairwell
    - [1.5, 4.0, 1.0]     #   first floor
    - [0.0, 4.0, 1.0]     #   out at the far side
  timing: speed           # ours: speed (times from `speed`) | times (give `times`, one per waypoint)
  speed: 0.6              # ours: cruise speed [m/s]
  yaw_rate: 0.5           # ours: [rad/s] for segments that mostly turn
  ramp_time: 2.0          # ours: extra [s] for the first and the last segment
  yaw_mode: waypoints     # ours: fixed (one `yaw`) | waypoints (`yaws`, one per waypoint)
  yaws: [0.0, 0.0, 0.8, 1.57, 2.4, 3.14]   # ours: [rad]: the box turns with the corridor
  feasibility: refuse     # ours: refuse | time_scale
