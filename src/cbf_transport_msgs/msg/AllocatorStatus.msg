# The allocator's payload controller and force split at one control step.

uint8 SPLIT_MIN_NORM = 0         # minimum-norm split (eq. 17)
uint8 SPLIT_CONSTRAINED = 1      # constrained split solved, no constraint binding
uint8 SPLIT_CONSTRAINED_ACTIVE = 2  # constrained split solved with a binding cone or tension constraint
uint8 SPLIT_FALLBACK = 3         # constrained split failed; minimum-norm split clipped and sent
uint8 SPLIT_DEGRADED = 4         # fewer UAVs than needed for full wrench control: safe fallback

std_msgs/Header header                     # stamp: stamp of the plant state of this step; frame_id: "world"
geometry_msgs/Point reference_position     # x_L^d [m; world]
geometry_msgs/Vector3 reference_velocity   # dx_L^d/dt [m/s; world]
geometry_msgs/Quaternion reference_orientation  # R_L^d, body -> world [unit quaternion]
geometry_msgs/Vector3 desired_force        # F^d (eq. 12) [N; world]
geometry_msgs/Vector3 desired_moment       # M^d (eq. 13) [N m; body]
float64 wrench_residual                    # |P mu^d - [R^T F^d; M^d]|, wrench the split could not deliver [N, N m]
uint8 split_status                         # one of the SPLIT_* constants above
float64 solve_time                         # wall time of the split [s]
geometry_msgs/Vector3 payload_force_disturbance_estimate   # Delta-bar_xL [N; world]
geometry_msgs/Vector3 payload_moment_disturbance_estimate  # Delta-bar_RL [N m; body]
bool estimates_held                        # estimator integration was paused this step (anti-windup) [-]
uint32[] active_uavs                       # UAVs included in the split [-]
