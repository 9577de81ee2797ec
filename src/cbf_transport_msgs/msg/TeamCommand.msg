# The allocator's commands to every UAV for one control step, in one message (the team command
# layout, launch.command_layout: team): one delivery per reader instead of one per UAV and reader,
# the way a motion-capture system sends every body in one frame. Each UAV's node takes this one
# message and uses the element whose uav_index is its own; the UAV nodes stay independent.

std_msgs/Header header                           # stamp: stamp of the plant state these commands were computed from; frame_id: "world"
cbf_transport_msgs/AllocatorCommand[] commands   # one per UAV commanded this step (the active UAVs, in index order); a UAV the allocator no longer commands (lost) has no element
