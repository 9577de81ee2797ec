# The allocator's command to UAV i for one control step: the desired cable force and what
# the UAV controller needs from the payload side.

std_msgs/Header header                           # stamp: stamp of the plant state this command was computed from; frame_id: "world"
uint32 uav_index                                 # i, 1-based [-]
geometry_msgs/Vector3 desired_cable_force        # mu_i^d, force the cable should apply to the payload [N; world]
geometry_msgs/Vector3 payload_acceleration       # d^2 x_L/dt^2 predicted for this step, used in a_i (eq. 10) [m/s^2; world]
geometry_msgs/Vector3 payload_angular_acceleration  # dOmega_L/dt predicted for this step, used in a_i [rad/s^2; body]
geometry_msgs/Vector3 position_error             # e_xL = x_L - x_L^d [m; world]
geometry_msgs/Vector3 velocity_error             # de_xL/dt = v_L - v_L^d [m/s; world]
geometry_msgs/Vector3 attitude_error             # e_RL = ((R^d)^T R - R^T R^d)^vee / 2 [-; body]
geometry_msgs/Vector3 angular_velocity_error     # e_Omega = Omega_L - R^T R^d Omega^d [rad/s; body]
bool hold_estimates                              # true: the UAV must not integrate its disturbance estimate this step (anti-windup) [-]
