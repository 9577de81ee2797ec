# The live reference (issue 13): the payload flies the paper's sine (section 5.1, entered
# smoothly) and, during
# the run, a client sends it new paths (cbf_send_path): at t = 6 s a figure eight to switch to
# at t = 8 s, placed where the reference comes to rest (--relative); at t = 10 s a path far
# too fast for the cones, which the allocator rejects with the reason, keeping the figure
# eight. Every section not given here is the default (config/paper.yaml: disturbances on,
# controller `robust`). Two shells, the same ROS_DOMAIN_ID:
#   ROS_DOMAIN_ID=42 ros2_ws/cbf run cbf_launch --config config/live_switch.yaml
#   ROS_DOMAIN_ID=42 ros2_ws/cbf run cbf_send_path config/paths/live_figure8.yaml --relative --at 8 --after 6
#   ROS_DOMAIN_ID=42 ros2_ws/cbf run cbf_send_path config/paths/live_too_fast.yaml --relative --at 12 --after 10
# The same run in process, with its figure: python -m cbf_transport_bringup.live_figure
run:
  duration: 34.0          # ours: 8 s of the sine, the transition and the 20 s figure eight [s]
  min_duration: 14.0      # ours: a short run (CBF_MAX_DURATION) still takes both paths of the README's example
  window_start: 5.0       # ours: RMS/max tracking errors after the start [s]

trajectory:
  type: paper_sine
  start: smooth           # ours: speed and yaw blended in over 4 s

simulator:
  control_rate: 100.0     # ours: the live demo runs in real time with the recorder: 200 Hz asks 250 lockstep steps/s of the preflight, at the limit of two cores (171-222 measured in CI)
  substeps: 10            # ours: RK4 steps per control period (still 1 ms)
