# State of cable i and of the UAV at its upper end, at one plant step.
# q_i is the unit vector from the payload attachment point R_L rho_i to UAV i, so that
# x_i = x_L + R_L rho_i + l_i q_i; the cable's tension pulls the payload along +q_i.

std_msgs/Header header                   # stamp: plant time, equal to the PayloadState stamp of the same step; frame_id: "world"
uint32 uav_index                         # i, 1-based index of the UAV and its cable [-]
geometry_msgs/Vector3 direction          # q_i, unit cable direction, payload -> UAV [-; world]
geometry_msgs/Vector3 angular_velocity   # omega_i, with dq_i/dt = omega_i x q_i and omega_i . q_i = 0 [rad/s; world]
float64 length                           # l_i [m]
geometry_msgs/Point uav_position         # x_i = x_L + R_L rho_i + l_i q_i [m; world]
geometry_msgs/Vector3 uav_velocity       # v_i = dx_i/dt [m/s; world]
float64 tension                          # cable tension along q_i [N]; <= 0 means slack: the rigid-cable model no longer holds
