# The allocator's answer to a PathSegments request (topic /allocator/path_status; reliable,
# transient local, so a client that subscribes late still gets it). One answer per request.

std_msgs/Header header                 # stamp: plant time of the allocator's last step when it decided; frame_id: "world"
uint32 id                              # the request's id
bool accepted                          # true: the reference switches as below; false: the current path is kept
string reason                          # rejected: what is wrong and how to fix it; accepted: notes (transition chosen, time scaling, a path it supersedes), or empty
builtin_interfaces/Time switch_time    # accepted: control steps stamped >= this follow the transition
float64 transition                     # accepted: length of the transition [s]
builtin_interfaces/Time path_start_time   # accepted: switch_time + transition, the path's time 0
builtin_interfaces/Time path_end_time     # accepted: the end of the path; after it the reference holds its last point
float64 time_scale                     # 1, or how many times slower the path is flown (trajectory.feasibility: time_scale)
