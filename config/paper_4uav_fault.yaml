# Losing a UAV mid-path (issue 6, item 3): the paper's scenario with 4 UAVs, rho at the 4 top
# corners of the box, the smooth start; UAV 2 is SIGKILLed at plant time 8 s. The plant marks
# it lost after faults.lockstep_timeout wall seconds without its command and releases its cable
# (faults.uav_loss = drop; 'hold' = zero thrust, it hangs on its cable and the other three lose
# the path; 'hover' = its autopilot carries its own weight, the cable stays on); the team state
# says so and the allocator re-solves the split over UAVs 1, 3, 4 at that step.
#   ros2_ws/cbf run cbf_launch --config config/paper_4uav_fault.yaml --out out/fault4
#   ros2_ws/cbf run python -m cbf_transport_bringup.fault_report out/fault4/bag
base: paper.yaml            # everything not set here is config/paper.yaml's

run:
  duration: 16.0            # ours: 8 s before the fault, 8 s after
  min_duration: 9.5         # ours: a short run (CBF_MAX_DURATION) still shows the loss and the re-split

system:
  attachment_points:        # ours: 4 UAVs at the 4 top corners of the box [m; body]
    - [0.4, 0.3, 0.2]
    - [-0.4, 0.3, 0.2]
    - [-0.4, -0.3, 0.2]
    - [0.4, -0.3, 0.2]

trajectory:
  start: smooth             # ours: speed and yaw blended in over blend_time

controller:
  split:
    mode: constrained       # ours: the central layer; after the loss the minimum-norm split over
                            # the three corners asks one cable to push (measured: cable 4 slack
                            # for 1.7 s, -2.3 N, RMS 10 cm); the constrained split keeps T >= T_min

faults:
  kill: [uav2:8.0]          # ours: SIGKILL UAV 2's node at plant time 8 s
  lockstep_timeout: 2.0     # ours: wall seconds the plant waits for a UAV before it is lost
  peer_timeout: 3.0         # ours: wall seconds of silence before a peer is declared silent
  uav_loss: drop            # ours: release a lost UAV's cable
