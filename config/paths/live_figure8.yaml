# A figure eight sent as a live path (cbf_send_path): 3 m x 1.5 m through 9 waypoints, about
# 0.5 m/s, at rest at both ends; the keys of a `trajectory` section of type waypoints. Sent
# with --relative it is flown where the reference is at the switch.
#   ros2_ws/cbf run cbf_send_path config/paths/live_figure8.yaml --relative --at 8
path:
  type: waypoints
  waypoints:              # ours: [x, y, z] [m; world] (offsets with --relative)
    - [0.0, 0.0, 0.0]
    - [1.061, 0.75, 0.0]
    - [1.5, 0.0, 0.0]
    - [1.061, -0.75, 0.0]
    - [0.0, 0.0, 0.0]
    - [-1.061, 0.75, 0.0]
    - [-1.5, 0.0, 0.0]
    - [-1.061, -0.75, 0.0]
    - [0.0, 0.0, 0.0]
  timing: speed
  speed: 0.5              # ours: cruise speed [m/s]
  ramp_time: 1.5          # ours: extra [s] for the first and the last segment
  yaw_mode: fixed
  yaw: 0.0                # ours: [rad]
