"""Synthetic messages and bags for the bringup tests (no rclpy): every field filled, and a run
of the graph's topics with known metrics."""

from __future__ import annotations

import math
import os
import random
import sys
from pathlib import Path

import numpy as np
from rosbags.typesys.base import Nodetype

from cbf_transport_common import topics as T
from cbf_transport_recording import bag

VENV_PYTHON = Path(sys.executable)
_NUMPY = {'float64': np.float64, 'float32': np.float32, 'int8': np.int8, 'uint8': np.uint8,
          'int16': np.int16, 'uint16': np.uint16, 'int32': np.int32, 'uint32': np.uint32,
          'int64': np.int64, 'uint64': np.uint64, 'bool': np.bool_, 'byte': np.uint8,
          'char': np.uint8}


def _base(typ: str, rng: random.Random):
    if typ == 'string':
        return f's{rng.randrange(10**6)}'
    if typ in ('float64', 'float32'):
        return float(np.float32(rng.uniform(-100, 100)))    # exact in both widths
    if typ == 'bool':
        return True
    return rng.randrange(1, 120)


def _value(store, desc, rng):
    kind, rest = desc
    if kind == Nodetype.BASE:
        return _base(rest[0], rng)
    if kind == Nodetype.NAME:
        return fill(store, rest, rng)
    (sub_kind, sub), count = rest
    n = count if kind == Nodetype.ARRAY else 3
    if sub_kind == Nodetype.BASE and sub[0] != 'string':
        return np.array([_base(sub[0], rng) for _ in range(n)], dtype=_NUMPY[sub[0]])
    return [_value(store, (sub_kind, sub), rng) for _ in range(n)]


def fill(store, msgtype: str, rng: random.Random | None = None):
    """A message of ``msgtype`` with every field set to a distinct non-default value."""
    rng = rng or random.Random(1)
    _, fields = store.fielddefs[msgtype]
    return store.types[msgtype](**{name: _value(store, d, rng) for name, d in fields})


def clean_env(tmp: Path) -> dict:
    """An environment with nothing of the workspace: no AMENT_PREFIX_PATH, no PYTHONPATH."""
    env = {'PATH': '/usr/bin:/bin', 'HOME': str(tmp), 'LANG': 'C.UTF-8',
           'TMPDIR': os.environ.get('TMPDIR', '/tmp')}
    return env


# --- a synthetic run with known answers -------------------------------------------------------

DT = 0.02
STEPS = 500                   # 10 s
WINDOW = 5.0
POS_ERR = 0.03                # constant position error after the window [m]
YAW_ERR = 0.02                # constant yaw error after the window [rad]
D23_MIN = -0.1                # at step STEPS // 2
H2_MIN = -0.002               # h_2 at step 300
H = {1: 0.015, 2: 0.01, 3: 0.005}   # h_i at the other steps (h <= 1 - cos theta_c = 0.019)
ACTIVE = {2: range(100, 150), 3: range(120, 170)}      # union: 70 steps
SLACK = {1: range(200, 203), 2: range(202, 203)}       # union: 3 steps
MIN_TENSION = -0.5
SLOW_SOLVES = 0.02            # fraction of QP solves taking 900 us (others 50 us)
SKIPPED = 5                   # steps k with k % 10 == SKIPPED: no QP ran (solve_time 0)
THETA_C = math.pi / 16
UAV_SIZE, UAV_THICKNESS = 0.2, 0.15
SCENARIO = {'system': {'cone_half_angle': THETA_C, 'uav_size': UAV_SIZE, 'uav_thickness': UAV_THICKNESS},
            'controller': {'cbf': {'enabled': True}}}


def _quat_z(angle: float):
    return (0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2))


def d23(k: int, steps: int = STEPS) -> float:
    return 0.3 + 0.4 * math.cos(2 * math.pi * k / steps)


def uav_xy(k: int, steps: int = STEPS) -> dict[int, tuple[float, float]]:
    """Horizontal offsets of the UAVs from the payload (all at one height: D = distance - s):
    UAV 2 and 3 apart by D_23 + s, UAV 1 one metre ahead of their midpoint."""
    half = 0.5 * (d23(k, steps) + UAV_SIZE)
    return {1: (1.0, 0.0), 2: (0.0, half), 3: (0.0, -half)}


def d12(k: int, steps: int = STEPS) -> float:
    return math.hypot(1.0, 0.5 * (d23(k, steps) + UAV_SIZE)) - UAV_SIZE


def synthetic_messages(store, *, cbf: bool = True, n: int = 3, steps: int = STEPS):
    """(topic, msgtype, message, stamp_ns) of an ``n``-UAV (n <= 3) run with the answers above."""
    M = store.types
    Time, Header = M['builtin_interfaces/msg/Time'], M['std_msgs/msg/Header']
    V3, Pt, Q = M['geometry_msgs/msg/Vector3'], M['geometry_msgs/msg/Point'], \
        M['geometry_msgs/msg/Quaternion']
    gt = T.graph_topics(n)
    slow_every = int(round(1 / SLOW_SOLVES))
    solve_k = 0
    for k in range(steps):
        ns = k * int(DT * 1e9)
        t = k * DT
        stamp = Time(sec=ns // 10**9, nanosec=ns % 10**9)
        hdr = Header(stamp=stamp, frame_id='world')
        ref = np.array([t, 2.5 * math.sin(0.2 * math.pi * t), 0.0])
        ref_yaw = math.atan2(2.5 * 0.2 * math.pi * math.cos(0.2 * math.pi * t), 1.0)
        err = POS_ERR if t >= WINDOW else 0.5
        yaw_err = YAW_ERR if t >= WINDOW else 0.3
        pos = ref + np.array([err, 0.0, 0.0])
        out = []
        uavs = []
        xy = uav_xy(k, steps)
        for i in range(1, n + 1):
            tension = 5.0
            if k in SLACK.get(i, ()):
                tension = MIN_TENSION if i == 1 else 0.0
            h = H2_MIN if (i == 2 and k == 300) else H[i]
            qz = h + math.cos(THETA_C)
            q = (math.sqrt(1 - qz * qz), 0.0, qz)
            up = pos + np.array([xy[i][0], xy[i][1], 1.2])
            prev_active = (k - 1) in ACTIVE.get(i, ())      # the echo of the previous command
            uavs.append(M['cbf_transport_msgs/msg/UavState'](
                uav_index=i, status=0, cable_direction=V3(x=q[0], y=q[1], z=q[2]),
                cable_angular_velocity=V3(x=0.0, y=0.0, z=0.0), cable_length=1.0,
                position=Pt(x=up[0], y=up[1], z=up[2]), velocity=V3(x=1.0, y=0.0, z=0.0),
                tension=tension, slack=tension <= 0.0, command_valid=k > 0,
                command_stamp=Time(sec=max(ns - int(DT * 1e9), 0) // 10**9,
                                   nanosec=max(ns - int(DT * 1e9), 0) % 10**9),
                disturbance_estimate=V3(x=0.0, y=0.0, z=0.0), constraint_active=cbf and prev_active))
        out.append((T.TEAM_STATE, M['cbf_transport_msgs/msg/TeamState'](
            header=hdr, step=k, payload_position=Pt(x=pos[0], y=pos[1], z=pos[2]),
            payload_velocity=V3(x=1.0, y=0.0, z=0.0), payload_orientation=Q(*_quat_z(ref_yaw + yaw_err)),
            payload_angular_velocity=V3(x=0.0, y=0.0, z=0.0), uavs=uavs)))
        out.append((T.ALLOCATOR_STATUS, M['cbf_transport_msgs/msg/AllocatorStatus'](
            header=hdr, reference_position=Pt(x=ref[0], y=ref[1], z=ref[2]),
            reference_velocity=V3(x=1.0, y=0.0, z=0.0), reference_orientation=Q(*_quat_z(ref_yaw)),
            desired_force=V3(x=0.0, y=0.0, z=47.0), desired_moment=V3(x=0.0, y=0.0, z=0.0),
            wrench_residual=0.0, split_status=0, solve_time=2e-5,
            payload_force_disturbance_estimate=V3(x=0.0, y=0.0, z=0.0),
            payload_moment_disturbance_estimate=V3(x=0.0, y=0.0, z=0.0), estimates_held=False,
            active_uavs=np.arange(1, n + 1, dtype=np.uint32))))
        out.append((T.PLANT_STATUS, M['cbf_transport_msgs/msg/PlantStatus'](
            header=hdr, mode=0, state=1 if k < steps - 1 else 2, steps=k, slack_steps=0,
            contact_steps=0, min_tension=0.0, rejected_commands=0, late_commands=0,
            missing_commands=0, stopped_uavs=np.zeros(0, dtype=np.uint32), message='')))
        for i in range(1, n + 1):
            out.append((T.allocator_command(i), M['cbf_transport_msgs/msg/AllocatorCommand'](
                header=hdr, uav_index=i, desired_cable_force=V3(x=0.0, y=0.0, z=15.0),
                payload_acceleration=V3(x=0.0, y=0.0, z=0.0),
                payload_angular_acceleration=V3(x=0.0, y=0.0, z=0.0),
                position_error=V3(x=err, y=0.0, z=0.0), velocity_error=V3(x=0.0, y=0.0, z=0.0),
                attitude_error=V3(x=0.0, y=0.0, z=0.0),
                angular_velocity_error=V3(x=0.0, y=0.0, z=0.0), hold_estimates=False)))
            out.append((T.thrust_command(i), M['cbf_transport_msgs/msg/ThrustCommand'](
                header=hdr, uav_index=i, thrust=V3(x=0.0, y=0.0, z=25.0),
                disturbance_estimate=V3(x=0.0, y=0.0, z=0.0),
                constraint_active=k in ACTIVE.get(i, ()))))
            h = H2_MIN if (i == 2 and k == 300) else H[i]
            if cbf and k % 10 == SKIPPED:
                solve = 0.0                    # the filter did not need the QP this step
            elif cbf:
                solve_k += 1
                solve = 9e-4 if solve_k % slow_every == 0 else 5e-5
            out.append((T.safety_status(i), M['cbf_transport_msgs/msg/SafetyStatus'](
                header=hdr, uav_index=i, barrier=h, barrier_rate=0.0, constraint_margin=0.1,
                relaxation=0.0, constraint_active=k in ACTIVE.get(i, ()),
                qp_status=0 if cbf else 4, solve_time=solve if cbf else 0.0,
                correction=0.0)))
        for topic, msg in out:
            yield topic, gt[topic], msg, ns


def write_synthetic_run(path: Path, *, cbf: bool = True, storage: str = 'mcap', n: int = 3,
                        steps: int = STEPS, scenario: bool = True, safety: bool = True) -> dict[str, int]:
    """Write a synthetic run's bag (its scenario in the metadata, as the recorder stores it);
    returns the count per topic."""
    import json
    store = bag.make_typestore()
    sc = dict(SCENARIO, controller={'cbf': {'enabled': cbf}})
    custom = {'cbf_transport.scenario': json.dumps(sc)} if scenario else {}
    with bag.BagWriter(path, storage=storage, flush_interval=3600, custom_data=custom) as w:
        for topic, typ in T.graph_topics(n).items():
            w.add_topic(topic, typ)
        for topic, typ, msg, ns in synthetic_messages(store, cbf=cbf, n=n, steps=steps):
            if safety or not topic.endswith('/safety_status'):
                w.write(topic, store.serialize_cdr(msg, typ), ns + 1)
        return w.counts
