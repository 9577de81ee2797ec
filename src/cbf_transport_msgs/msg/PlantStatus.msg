# Health and counters of the plant (simulator or vehicle bridge).

uint8 MODE_LOCKSTEP = 0      # a step is integrated only once every UAV's command for the previous step arrived
uint8 MODE_REALTIME = 1      # steps on a wall-clock timer, holding each UAV's last command

uint8 STATE_WAITING = 0      # waiting for the controllers (subscriptions, or every UAV's answer to t = 0)
uint8 STATE_RUNNING = 1      # stepping
uint8 STATE_FINISHED = 2     # reached the end of the run (graph.duration)
uint8 STATE_ALL_LOST = 3     # every UAV is lost: the plant stopped stepping
uint8 STATE_FAILED = 4       # the plant stopped: its state diverged or became invalid
uint8 STATE_STOPPED = 5      # shut down (signal) before the end of the run

std_msgs/Header header       # stamp: plant time; frame_id: "world"
uint8 mode                   # MODE_LOCKSTEP or MODE_REALTIME
uint8 state                  # one of the STATE_* constants above
uint64 steps                 # control steps integrated so far [-]
uint64 slack_steps           # control steps in which some cable was slack (rigid-cable plant: tension <= 0) [-]
uint64 contact_steps         # control steps with a contact between bodies (a plant that models contact; else 0) [-]
float64 min_tension          # smallest cable tension seen so far [N]
uint64 rejected_commands     # commands refused: NaN, inf, implausible magnitude, unknown UAV index [-]
uint64 late_commands         # commands that arrived after their step [-]
uint64 missing_commands      # real-time mode: UAV-steps integrated with a held command [-]
uint32[] stopped_uavs        # UAVs whose commands are no longer applied (lost) [-]
string message               # human-readable summary of the last problem, empty when healthy
