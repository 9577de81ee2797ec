# UAV i's thrust for one control step, and its disturbance estimate.

std_msgs/Header header                   # stamp: stamp of the plant state this command answers (lockstep key); frame_id: "world"
uint32 uav_index                         # i, 1-based [-]
geometry_msgs/Vector3 thrust             # u_i, total thrust force of UAV i (gravity not included) [N; world]
geometry_msgs/Vector3 disturbance_estimate  # Delta-bar_xi after this step's update: the value both UAV i and the allocator use at the next step [N; world]
bool constraint_active                   # UAV i's CBF row changed its nominal input at this step (= SafetyStatus.constraint_active); the allocator pauses its estimators on it (anti-windup) [-]
