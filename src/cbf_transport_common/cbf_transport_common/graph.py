"""Settings every node of the graph shares: how long the run lasts, whether a recorder is part
of it (so a node waits for the recorder's subscriptions before its first message), how long to
wait for discovery, and which UAVs are active. The ``graph`` section of a config file; the
launcher fills it in."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .schema import Schema, spec
from .topics import COMMAND_LAYOUTS

UAV_LOSS = ('hold', 'drop', 'hover')


@dataclass(frozen=True)
class FaultSettings(Schema):
    """The fault-handling keys shared by a scenario's ``faults`` section and every node's
    ``graph`` section (one definition for both; see :class:`GraphParams` for their meaning)."""

    peer_timeout: float = spec(5.0, lo=0.0, lo_open=True, what=(
        'wall seconds of silence after which a peer is declared silent (safe hold / dropped '
        'from the split)'))
    lockstep_timeout: float = spec(10.0, lo=0.0, lo_open=True, what=(
        'wall seconds a lockstep step waits for a UAV before that UAV is declared lost'))
    link_delay: float = spec(0.0, lo=0.0, hi=10.0, what=(
        'real time: wall seconds each allocator command is delayed'))
    link_drop: float = spec(0.0, lo=0.0, hi=1.0, hi_open=True, what=(
        'real time: probability an allocator command is dropped'))
    link_seed: int = spec(0, lo=0, what='seed of the drop RNG')
    uav_loss: str = spec('hold', choices=UAV_LOSS, what=(
        'a lost UAV: hold = zero thrust, its mass hangs on its cable; drop = its cable is '
        'released from the payload; hover = its own autopilot carries its weight (m_i g e3)'))

    def fault_settings(self) -> dict:
        """These keys and their values (what the launcher puts in every node's ``graph``)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(FaultSettings)}


@dataclass(frozen=True)
class GraphParams(FaultSettings):
    """Attributes:
        duration: plant time at which the plant stops stepping [s]; 0 = run until stopped.
        record: a recorder is part of the graph: publishers wait for its subscription too.
        discovery_timeout: wall time a node waits for its peers before its first message [s].
        lockstep: the plant runs in lockstep (nodes wait for complete inputs of each step).
        lockstep_timeout: lockstep: wall seconds the plant waits for a UAV's command of the
            current step before it declares that UAV lost (generous: a slow machine must not
            change a lockstep run's result).
        counts_dir: folder where the node writes ``<node>.json`` with the number of messages
            it published per topic when it shuts down ('' = don't).
        peer_timeout: wall seconds without a message from a peer the node is waiting for after
            which that peer is declared silent (logged, reported in the node's status; a UAV
            node sends its safe-hold input, the allocator drops a silent UAV from the split).
        link_delay: real time only: wall seconds every allocator -> UAV command is held back
            before it is sent (emulated link latency; 0 = none).
        link_drop: real time only: probability that an allocator -> UAV command is dropped
            (emulated lossy link; 0 = none), drawn from a RNG seeded with ``link_seed``.
        link_seed: seed of the drop RNG (runs with the same seed drop the same messages).
        telemetry_decimation: telemetry (safety status, allocator status, separations, /clock)
            goes out every this many control steps, and only while something subscribes.
        command_layout: how the allocator's commands travel: ``per_uav``, one ``AllocatorCommand``
            per UAV on ``/uav<i>/allocator_command``; ``team``, one ``TeamCommand`` with every
            UAV's on ``/team/allocator_command`` (one publish per step instead of n; each UAV
            node takes the message and uses its own element).
        visualizer: a visualiser is part of the graph: the plant waits for its subscription to
            ``/viz/team_state`` before the first step (so a recorded scene starts at t = 0).
        viz_rate: the plant publishes ``/viz/team_state`` (a copy of the team state for the
            live 3D view) every ``round(control_rate / viz_rate)`` steps, only while something
            subscribes [Hz of plant time]; 0 = never.
        kill_at: plant time [s] at which this node crashes on purpose (``faults.kill``): it
            SIGKILLs itself when its first input stamped at or after it arrives
            (``lifetime.InjectedCrash``); < 0 = never.
        uav_loss: what the plant does with a lost UAV: ``hold`` = its thrust is zero and its
            mass stays on its cable (hangs from the payload); ``drop`` = its cable is released
            from the payload (the others go on as a smaller team); ``hover`` = its autopilot
            carries its own weight (thrust m_i g e3), the cable stays on.
    """

    duration: float = spec(0.0, lo=0.0, what='plant time at which the run ends, in s; 0 = until stopped')
    kill_at: float = spec(-1.0, what=(
        'plant time [s] at which this node SIGKILLs itself (faults.kill: an injected crash at a reproducible '
        'step); < 0 = never'))
    record: bool = spec(False, what='a recorder subscribes to every topic')
    discovery_timeout: float = spec(30.0, lo=0.0, lo_open=True, what='wall seconds to wait for peers')
    lockstep: bool = spec(True, what='true when the plant steps in lockstep with the controllers')
    counts_dir: str = spec('', what='folder for <node>.json with published message counts')
    telemetry_decimation: int = spec(1, lo=1, hi=1_000_000, what=(
        'control steps between two telemetry messages (sent only while something subscribes)'))
    viz_rate: float = spec(30.0, lo=0.0, hi=10_000.0, what=(
        'Hz of plant time of /viz/team_state (the live 3D view), sent only while something '
        'subscribes; 0 = off'))
    visualizer: bool = spec(False, what=(
        'a visualiser is part of the graph: the plant waits for it before the first step'))
    command_layout: str = spec('per_uav', choices=COMMAND_LAYOUTS, what=(
        "the allocator's commands: per_uav = one message per UAV on /uav<i>/allocator_command; team = "
        'all in one TeamCommand on /team/allocator_command, each UAV taking its element'))
    estimator: bool = spec(False, what=(
        'an estimator node is part of the graph (sensors.enabled): it subscribes to the thrusts too, '
        'so a UAV waits for it and the plant before its first thrust'))

def expected_subscribers(topic_kind: str, n: int, record: bool, estimator: bool = False) -> int:
    """How many subscriptions each publisher of the graph must have matched before it may
    publish its first message (so no message of a lockstep run is lost to discovery).

    ``team_state``: allocator + n UAVs; ``allocator_command``: that UAV; ``team_command`` (every
    UAV's command in one message): the n UAVs; ``thrust_command``: the
    plant, and the estimator when it is part of the graph (counting only the plant there, a UAV
    could see the estimator and the recorder matched before the plant, and its first thrust
    never reached the plant: the lockstep run then stalled until the UAV was declared lost);
    telemetry (``safety_status``, ``allocator_status``, ``plant_status``): nobody but the recorder.
    """
    base = {'team_state': 1 + n, 'allocator_command': 1, 'team_command': n,
            'thrust_command': 2 if estimator else 1}.get(topic_kind, 0)
    return base + (1 if record else 0)


def run_ended(graph: GraphParams, last_stamp_ns: int) -> bool:
    """Whether the newest team state (stamped ``last_stamp_ns``) was the run's last: the plant is
    quiet after it by design, which is not a fault."""
    return bool(graph.duration) and last_stamp_ns >= round(graph.duration * 1e9)
