# One motion-capture frame: the poses of the tracked rigid bodies at one capture instant.

std_msgs/Header header           # stamp: the capture time [plant clock]; frame_id: the world frame ("world")
NamedPose[] poses                # the bodies seen in this frame (a body the cameras lost is absent)
