# The whole team at one plant step: the payload, every cable and UAV, and what the plant applied
# of each UAV's last command. One message per control step, the way a motion-capture system
# publishes all its bodies at once: the allocator and every UAV node take this one message.
# World frame: e3 = [0 0 1] points up, gravity is -g e3. Body frame: origin at the payload's
# centre of mass, axes fixed to the box.

std_msgs/Header header                           # stamp: plant time t_k, the key every controller pairs its inputs by; frame_id: "world"
uint64 step                                      # k: control steps integrated before this state [-]
geometry_msgs/Point payload_position             # x_L, centre of mass [m; world]
geometry_msgs/Vector3 payload_velocity           # v_L = dx_L/dt [m/s; world]
geometry_msgs/Quaternion payload_orientation     # R_L, rotation body -> world [unit quaternion x y z w]
geometry_msgs/Vector3 payload_angular_velocity   # Omega_L [rad/s; body]
cbf_transport_msgs/UavState[] uavs               # every configured UAV, in index order 1..N
