# What a bridge to real vehicles measures, for the estimator (docs/bridge_contract.md, the
# measurement contract): the motion-capture frames that arrived since the previous message, oldest
# first, and what the bridge knows of each vehicle. A bridge in real time publishes one as each
# frame arrives; a simulated plant publishes one per control step (lockstep and real time),
# stamped with the step, holding the frames whose arrival (capture + latency) falls in that step
# -- none at most steps at 200 Hz with 120 Hz frames. The estimator steps on it.

std_msgs/Header header           # stamp: the time up to which frames were delivered [plant clock]; frame_id: "world"
MocapFrame[] frames              # in capture order; may be empty
uint8[] uav_status               # per UAV (index i-1): UavState.ACTIVE, STOPPED (lost, cable on) or RELEASED
