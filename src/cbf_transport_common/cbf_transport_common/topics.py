"""Names and QoS of every topic of the graph (the bridge contract lives in docs/bridge_contract.md).

Plain data: the ROS glue (``ros.py``) turns the QoS specs into ``rclpy.qos.QoSProfile``. Per-UAV
topics are relative names under the namespace ``uav<i>`` (1-based), as nav2's multi-robot
bring-up does, so one executable serves every vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class QosSpec:
    reliable: bool = True
    transient_local: bool = False
    depth: int = 100


# Every topic is reliable with a deep history: a reliable writer drops a sample a slow reader
# has not acknowledged once its KEEP_LAST history is full, and the recorder (which writes to
# disk, at a lower CPU priority than the control loop) can lag it by seconds on a loaded
# machine; 5000 samples are 25 s at 200 Hz (a few MB), so a bag still holds every message
# published (checked at the end of every launch). Controllers read one message per step.
HISTORY = 5000
LOCKSTEP = QosSpec(reliable=True, transient_local=False, depth=HISTORY)
# Status and diagnostics: reliable too, so the recorder's counts equal the published counts, and
# transient local: a status is sent only every status_period or on a change, so a subscriber that
# matches late (the launcher, a monitoring tool) must still get the latest -- above all the
# final "finished" one, or it would wait for the end of a run that is over.
STATUS = QosSpec(reliable=True, transient_local=True, depth=1000)
# Per-step telemetry (safety status, allocator status, separations): reliable and deep for the
# recorder's counts, volatile (a late monitor wants the newest, not a thousand old samples).
TELEMETRY = QosSpec(reliable=True, transient_local=False, depth=HISTORY)
# /clock: rclpy's time source subscribes best effort, depth 1, which a reliable writer serves;
# reliable and deep so the recorder gets every tick too.
CLOCK = QosSpec(reliable=True, transient_local=False, depth=HISTORY)

# The live 3D view: the plant's decimated copy of the team state, best effort depth 1 (a slow
# viewer drops frames, it never holds the plant back); the visualiser's markers and separations
# reliable and deep like telemetry, so a recording of them is complete.
VIZ = QosSpec(reliable=False, transient_local=False, depth=1)

CLOCK_TOPIC = '/clock'
TEAM_STATE = '/team/state'
# The allocator's commands to every UAV in one message (launch.command_layout: team) instead of one
# /uav<i>/allocator_command per UAV (per_uav).
TEAM_COMMAND = '/team/allocator_command'
COMMAND_LAYOUTS = ('per_uav', 'team')
SEPARATIONS = '/separations'
PLANT_STATUS = '/plant/status'
ALLOCATOR_STATUS = '/allocator/status'
VIZ_TEAM_STATE = '/viz/team_state'
VIZ_MARKERS = '/viz/markers'
VIZ_SEPARATIONS = '/viz/separations'
# Measurements (docs/bridge_contract.md, the measurement contract): the plant (or a bridge) sends
# the motion-capture frames to the estimator, which publishes the team state the controllers read
# on TEAM_STATE; the plant's exact state goes to TRUE_STATE, for the recorder and the metrics only.
MEASUREMENTS = '/mocap/measurements'
TRUE_STATE = '/plant/true_state'


def odometry(body: str) -> str:
    """The estimator's ``nav_msgs/Odometry`` of one body (``payload``, ``uav1``, ...), with covariances."""
    return f'/estimator/{body}/odometry'


# The live reference: a client sends a path, the allocator answers (one answer per request).
PATH = '/allocator/path'
PATH_STATUS = '/allocator/path_status'
# A path is sent rarely: reliable, volatile (a path sent before the allocator listened is not
# replayed to it later; the client waits for the allocator's subscription).
PATH_QOS = QosSpec(reliable=True, transient_local=False, depth=10)


#: the topics published with :data:`STATUS` QoS (transient local). Their subscribers, the
#: recorder included, subscribe transient local too: a status published before a subscriber
#: matched (the first one, when the launcher's subscription let the plant start) is delivered
#: from the writer's history instead of being lost.
LATCHED_TOPICS = frozenset({PLANT_STATUS, PATH_STATUS})


def subscriber_qos(topic: str, depth: int) -> QosSpec:
    """The QoS a recorder or monitor subscribes ``topic`` with: reliable, ``depth`` deep, transient
    local for :data:`LATCHED_TOPICS` (a transient-local reader of a volatile writer would not
    match), volatile otherwise."""
    return QosSpec(reliable=True, transient_local=topic in LATCHED_TOPICS, depth=depth)


def uav_namespace(i: int) -> str:
    """Namespace of UAV ``i`` (1-based)."""
    return f'/uav{i}'


def allocator_command(i: int) -> str:
    return f'{uav_namespace(i)}/allocator_command'


def thrust_command(i: int) -> str:
    return f'{uav_namespace(i)}/thrust_command'


def safety_status(i: int) -> str:
    return f'{uav_namespace(i)}/safety_status'


def control_topics(n: int, layout: str = 'per_uav') -> dict[str, str]:
    """The topics of one control step of an ``n``-UAV graph (every step) -> message type; the
    allocator's commands go on the per-UAV topics (``per_uav``) or on :data:`TEAM_COMMAND`
    (``team``), by the ``layout`` of :data:`COMMAND_LAYOUTS`."""
    if layout not in COMMAND_LAYOUTS:
        raise ValueError(f'command layout {layout!r}: use one of {", ".join(COMMAND_LAYOUTS)}')
    topics = {TEAM_STATE: 'cbf_transport_msgs/msg/TeamState'}
    if layout == 'team':
        topics[TEAM_COMMAND] = 'cbf_transport_msgs/msg/TeamCommand'
    for i in range(1, n + 1):
        if layout == 'per_uav':
            topics[allocator_command(i)] = 'cbf_transport_msgs/msg/AllocatorCommand'
        topics[thrust_command(i)] = 'cbf_transport_msgs/msg/ThrustCommand'
    return topics


def telemetry_topics(n: int) -> dict[str, str]:
    """Telemetry: published only when something subscribes, every ``telemetry_decimation``
    steps (``/plant/status``: every ``status_period`` and on a change)."""
    topics = {PLANT_STATUS: 'cbf_transport_msgs/msg/PlantStatus',
              ALLOCATOR_STATUS: 'cbf_transport_msgs/msg/AllocatorStatus'}
    for i in range(1, n + 1):
        topics[safety_status(i)] = 'cbf_transport_msgs/msg/SafetyStatus'
    return topics


def reference_topics() -> dict[str, str]:
    """The live reference: paths sent by clients and the allocator's answers (only on a request)."""
    return {PATH: 'cbf_transport_msgs/msg/PathSegments', PATH_STATUS: 'cbf_transport_msgs/msg/PathStatus'}


def live_topics() -> dict[str, str]:
    """For live tools only (derived from the team state; not recorded by default)."""
    return {CLOCK_TOPIC: 'rosgraph_msgs/msg/Clock', SEPARATIONS: 'cbf_transport_msgs/msg/Separations',
            VIZ_TEAM_STATE: 'cbf_transport_msgs/msg/TeamState'}


def viz_topics() -> dict[str, str]:
    """What the visualiser node publishes (recorded when it runs with the recorder)."""
    return {VIZ_MARKERS: 'visualization_msgs/msg/MarkerArray',
            VIZ_SEPARATIONS: 'cbf_transport_msgs/msg/Separations'}


def measurement_topics(n: int) -> dict[str, str]:
    """With sensors (``sensors.enabled``): the measurements, the plant's true state and the
    estimator's odometry of every body (recorded besides the graph's topics)."""
    out = {MEASUREMENTS: 'cbf_transport_msgs/msg/Measurements', TRUE_STATE: 'cbf_transport_msgs/msg/TeamState'}
    for body in ['payload'] + [f'uav{i}' for i in range(1, n + 1)]:
        out[odometry(body)] = 'nav_msgs/msg/Odometry'
    return out


def graph_topics(n: int, layout: str = 'per_uav') -> dict[str, str]:
    """What the recorder records by default: the control topics (of the command ``layout``), the
    telemetry and the live reference's paths and answers."""
    return {**control_topics(n, layout), **telemetry_topics(n), **reference_topics()}
