"""Settings every node of the graph shares: how long the run lasts, whether a recorder is part
of it (so a node waits for the recorder's subscriptions before its first message), how long to
wait for discovery, and which UAVs are active. The ``graph`` section of a config file; the
launcher fills it in."""

from __future__ import annotations

from dataclasses import dataclass

from .validation import Section

UAV_LOSS = ('hold', 'drop', 'hover')


def read_fault_settings(sec: Section, d) -> dict:
    """The fault-handling keys shared by a scenario's ``faults`` section and every node's
    ``graph`` section, with their ranges (one definition for both); defaults from ``d``."""
    return dict(
        peer_timeout=sec.float('peer_timeout', d.peer_timeout, lo=0.0, lo_open=True,
                               what='wall seconds of silence after which a peer is declared '
                                    'silent (safe hold / dropped from the split)'),
        lockstep_timeout=sec.float('lockstep_timeout', d.lockstep_timeout, lo=0.0, lo_open=True,
                                   what='wall seconds a lockstep step waits for a UAV before '
                                        'that UAV is declared lost'),
        link_delay=sec.float('link_delay', d.link_delay, lo=0.0, hi=10.0,
                             what='real time: wall seconds each allocator command is delayed'),
        link_drop=sec.float('link_drop', d.link_drop, lo=0.0, hi=1.0, hi_open=True,
                            what='real time: probability an allocator command is dropped'),
        link_seed=sec.int('link_seed', d.link_seed, lo=0, what='seed of the drop RNG'),
        uav_loss=sec.str('uav_loss', d.uav_loss, choices=UAV_LOSS,
                         what='a lost UAV: hold = zero thrust, its mass hangs on its cable; '
                              'drop = its cable is released from the payload; '
                              'hover = its own autopilot carries its weight (m_i g e3)'),
    )


@dataclass(frozen=True)
class GraphParams:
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
        visualizer: a visualiser is part of the graph: the plant waits for its subscription to
            ``/viz/team_state`` before the first step (so a recorded scene starts at t = 0).
        viz_rate: the plant publishes ``/viz/team_state`` (a copy of the team state for the
            live 3D view) every ``round(control_rate / viz_rate)`` steps, only while something
            subscribes [Hz of plant time]; 0 = never.
        uav_loss: what the plant does with a lost UAV: ``hold`` = its thrust is zero and its
            mass stays on its cable (hangs from the payload); ``drop`` = its cable is released
            from the payload (the others go on as a smaller team); ``hover`` = its autopilot
            carries its own weight (thrust m_i g e3), the cable stays on.
    """

    duration: float = 0.0
    record: bool = False
    discovery_timeout: float = 30.0
    lockstep: bool = True
    counts_dir: str = ''
    lockstep_timeout: float = 10.0
    peer_timeout: float = 5.0
    link_delay: float = 0.0
    link_drop: float = 0.0
    link_seed: int = 0
    uav_loss: str = 'hold'
    telemetry_decimation: int = 1
    viz_rate: float = 30.0
    visualizer: bool = False

    @classmethod
    def from_section(cls, sec: Section) -> 'GraphParams':
        d = cls()
        out = cls(
            duration=sec.float('duration', d.duration, lo=0.0,
                               what='plant time at which the run ends, in s; 0 = until stopped'),
            record=sec.bool('record', d.record, what='a recorder subscribes to every topic'),
            discovery_timeout=sec.float('discovery_timeout', d.discovery_timeout, lo=0.0,
                                        lo_open=True, what='wall seconds to wait for peers'),
            lockstep=sec.bool('lockstep', d.lockstep,
                              what='true when the plant steps in lockstep with the controllers'),
            counts_dir=sec.str('counts_dir', d.counts_dir,
                               what='folder for <node>.json with published message counts'),
            telemetry_decimation=sec.int('telemetry_decimation', d.telemetry_decimation, lo=1,
                                         hi=1_000_000, what='control steps between two telemetry '
                                         'messages (sent only while something subscribes)'),
            viz_rate=sec.float('viz_rate', d.viz_rate, lo=0.0, hi=10_000.0,
                               what='Hz of plant time of /viz/team_state (the live 3D view), sent '
                                    'only while something subscribes; 0 = off'),
            visualizer=sec.bool('visualizer', d.visualizer, what='a visualiser is part of the '
                                'graph: the plant waits for it before the first step'),
            **read_fault_settings(sec, d),
        )
        sec.finish()
        return out


def expected_subscribers(topic_kind: str, n: int, record: bool) -> int:
    """How many subscriptions each publisher of the graph must have matched before it may
    publish its first message (so no message of a lockstep run is lost to discovery).

    ``team_state``: allocator + n UAVs; ``allocator_command``: that UAV; ``thrust_command``: the
    plant; telemetry (``safety_status``, ``allocator_status``, ``plant_status``): nobody but the
    recorder.
    """
    base = {'team_state': 1 + n, 'allocator_command': 1, 'thrust_command': 1}.get(topic_kind, 0)
    return base + (1 if record else 0)
