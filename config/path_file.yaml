# A path from a CSV file (issue 13): rows t, x, y, z[, yaw] (config/paths/lawnmower.csv, a
# lawnmower sweep), minimum-snap fit through every row, at rest at the first and the last row.
# Every section not given here is the default, which is the scenario of config/paper.yaml
# (section 5.1, disturbances on, controller `robust`).
#   ros2_ws/cbf run cbf_reference --config config/path_file.yaml
run:
  duration: 26.0          # ours: the file's 23 s and 3 s at rest at its end [s]
  window_start: 0.0       # ours: the path starts from rest: errors from t = 0

trajectory:
  type: file
  file: paths/lawnmower.csv   # ours: relative to this file's folder
  yaw: 0.0                # ours: yaw [rad] (the file has no yaw column)
  feasibility: refuse     # ours: refuse | time_scale
