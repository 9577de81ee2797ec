"""A consistent scene step for the 3D-view tests (``markers.FlightStep``), and the system it is of."""

from __future__ import annotations

import math

import numpy as np

from cbf_transport_common import geometry
from cbf_transport_common.system import SystemParams
from cbf_transport_viz import markers as mk

SYSTEM = SystemParams()


def make_step(seed: int = 0, tilt: float = 0.7, rotation=None) -> mk.FlightStep:
    """A consistent state: x_i = x_L + R_L rho_i + l_i q_i with cables tilted ``tilt`` of the cone."""
    rng = np.random.default_rng(seed)
    x_l = rng.uniform(-2, 2, 3)
    r_l = geometry.expm_so3(rng.normal(0, 0.2, 3)) if rotation is None else rotation
    th = SYSTEM.cone_half_angle
    q = []
    for _ in range(SYSTEM.n):
        ang, az = tilt * th * rng.uniform(0.2, 1.0), rng.uniform(0, 2 * math.pi)
        q.append([math.sin(ang) * math.cos(az), math.sin(ang) * math.sin(az), math.cos(ang)])
    q = np.array(q)
    anchors = x_l + SYSTEM.attachment_points @ r_l.T
    x = anchors + SYSTEM.cable_length[:, None] * q
    return mk.FlightStep(123_000_000, x_l, r_l, q, x, anchors, q[:, 2] - math.cos(th))
