# Health and counters of the plant (simulator or vehicle bridge).

uint8 MODE_LOCKSTEP = 0      # a step is integrated only once every UAV's command for the previous step arrived
uint8 MODE_REALTIME = 1      # steps on a wall-clock timer, holding each UAV's last command

std_msgs/Header header       # stamp: plant time; frame_id: "world"
uint8 mode                   # MODE_LOCKSTEP or MODE_REALTIME
uint64 steps                 # control steps integrated so far [-]
uint64 slack_steps           # control steps in which some cable tension was <= 0 (rigid-cable model invalid) [-]
float64 min_tension          # smallest cable tension seen so far [N]
uint64 rejected_commands     # commands refused: NaN, inf, implausible magnitude, unknown UAV index [-]
uint64 late_commands         # real-time mode: commands that arrived after their step [-]
uint64 missing_commands      # real-time mode: UAV-steps integrated with a held command [-]
uint32[] stopped_uavs        # UAVs whose thrust is zeroed (command missing longer than the timeout) [-]
string message               # human-readable summary of the last problem, empty when healthy
