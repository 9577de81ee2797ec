# Pairwise separations D (section 4.1) of all UAV pairs at one plant step.

std_msgs/Header header                   # stamp: plant time; frame_id: "world"
cbf_transport_msgs/SeparationPair[] pairs   # one entry per unordered pair i < j
