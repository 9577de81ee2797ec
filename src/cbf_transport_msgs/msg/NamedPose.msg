# The pose of one named rigid body in a motion-capture frame (the form of motion_capture_tracking's
# NamedPose, crazyswarm2), optionally with the velocity its tracker estimates.

string name                      # the body: "payload", "uav1", "uav2", ... [-]
geometry_msgs/Pose pose          # position [m; world] and orientation (body -> world, unit quaternion)
bool has_velocity                # the tracker sent a velocity (false: velocity is zeros, unused) [-]
geometry_msgs/Twist velocity     # linear [m/s; world] and angular [rad/s; body] velocity, when has_velocity
