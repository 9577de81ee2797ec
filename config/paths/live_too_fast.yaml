# A live path the team cannot fly (cbf_send_path): three waypoints 4 m apart at 4 m/s. The
# allocator rejects it, naming the first limit it breaks and how much slower it would need to
# be, and keeps its current path.
#   ros2_ws/cbf run cbf_send_path config/paths/live_too_fast.yaml --relative --at 12
path:
  type: waypoints
  waypoints:              # ours: [x, y, z] [m; world]
    - [0.0, 0.0, 0.0]
    - [4.0, 0.0, 0.0]
    - [4.0, 4.0, 0.0]
  timing: speed
  speed: 4.0              # ours: far beyond the ~1.2 m/s^2 the cones leave for the path
  ramp_time: 0.5
  yaw_mode: fixed
  yaw: 0.0
