# A new payload path for the allocator, sent during a run (the live reference; topic
# /allocator/path). The allocator checks it (continuity, the cones' and the thrust limits) and
# answers on /allocator/path_status with this id: accepted, or rejected with the reason (the
# current path is then kept). An accepted path is entered smoothly: at the switch the reference
# leaves its current path on a polynomial transition (continuous in position, velocity,
# acceleration, jerk, yaw and its first two rates) that ends on the path's start; the path's
# time 0 is the end of the transition. The path must end at rest; after its end the reference
# holds its last point.

std_msgs/Header header                 # stamp: when it was sent (not used); frame_id: "world" (or empty)
uint32 id                              # chosen by the sender; the answer carries it
builtin_interfaces/Time start_time     # plant time of the switch (the first control step stamped >= it leaves the current path); must be later than the allocator's last step. 0 = as soon as possible: the next step
float64 transition                     # length of the transition [s]; 0 = the shortest feasible one
bool relative                          # true: x, y, z are offsets from where the reference comes to rest over the transition: x(switch) + v(switch) transition / 2
cbf_transport_msgs/PathSegment[] segments   # the path, segment after segment (continuous at every join)
