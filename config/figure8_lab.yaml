# The lab profile of config/paper_lab.yaml (motion capture, the estimator, a motor lag, the robust
# margin) on the figure eight of config/figure8.yaml (issue 22's study): 6 m x 3 m, 16 s a lap.
#   ros2_ws/cbf run cbf_reference --config config/figure8_lab.yaml
base: paper_lab.yaml        # everything not set here is config/paper_lab.yaml's

run:
  duration: 36.0            # ours: the 4 s start and two laps [s]

trajectory:                 # figure8.yaml's (a trajectory of another type replaces the base's whole)
  type: figure8
  size: [6.0, 3.0]          # ours: extent [L_x, L_y] [m]
  period: 16.0              # ours: one lap [s]
  height: 0.0               # ours [m]
  origin: [0.0, 0.0, 0.0]   # ours [m]
  yaw_mode: along           # ours
  initial_yaw: 0.0          # ours [rad]
  blend_time: 4.0           # ours: smooth start from rest [s]
  feasibility: refuse       # ours
