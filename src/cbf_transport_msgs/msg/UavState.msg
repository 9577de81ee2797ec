# Cable i and the UAV at its upper end at one plant step (an element of TeamState.uavs), and what
# the plant applied of UAV i's last command.
# q_i is the unit vector from the payload attachment point R_L rho_i to UAV i, so that
# x_i = x_L + R_L rho_i + l_i q_i; the cable's tension pulls the payload along +q_i.

uint8 ACTIVE = 0      # flying on its own commands
uint8 STOPPED = 1     # lost: its commands are no longer applied (graph.uav_loss hold or hover); its cable stays on
uint8 RELEASED = 2    # lost, and its cable released from the payload (graph.uav_loss drop): the state below is frozen

uint32 uav_index                               # i, 1-based index of the UAV and its cable [-]
uint8 status                                   # ACTIVE, STOPPED or RELEASED
geometry_msgs/Vector3 cable_direction          # q_i, unit cable direction, payload -> UAV [-; world]
geometry_msgs/Vector3 cable_angular_velocity   # omega_i, with dq_i/dt = omega_i x q_i and omega_i . q_i = 0 [rad/s; world]
float64 cable_length                           # l_i, attachment point to UAV [m]
geometry_msgs/Point position                   # x_i [m; world]
geometry_msgs/Vector3 velocity                 # v_i = dx_i/dt [m/s; world]
float64 tension                                # cable tension along q_i [N]; a plant that models slack cables reports 0 when slack
bool slack                                     # the cable is slack (a rigid-cable plant: tension <= 0, its model no longer holds) [-]
bool command_valid                             # a command of this UAV has been applied (false until the first) [-]
builtin_interfaces/Time command_stamp          # stamp of the ThrustCommand applied over the step that led to this state
geometry_msgs/Vector3 disturbance_estimate     # Delta-bar_xi of that command (the allocator's input at this step) [N; world]
bool constraint_active                         # that command's CBF flag (the allocator pauses its estimators on it) [-]
