# State of the rigid payload (the box) at one plant step.
# World frame: e3 = [0 0 1] points up, gravity is -g e3. Body frame: origin at the payload's
# centre of mass, axes fixed to the box.

std_msgs/Header header                 # stamp: plant (sim) time of this state; frame_id: "world"
geometry_msgs/Point position           # x_L, centre of mass [m; world]
geometry_msgs/Vector3 velocity         # v_L = dx_L/dt [m/s; world]
geometry_msgs/Quaternion orientation   # R_L, rotation body -> world [unit quaternion x y z w]
geometry_msgs/Vector3 angular_velocity # Omega_L [rad/s; body]
