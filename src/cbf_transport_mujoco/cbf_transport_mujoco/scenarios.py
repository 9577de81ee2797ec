"""Two short scenarios where the MuJoCo plant and the project's rigid plant part ways, recorded step
by step for the tests (``tests/mujoco/test_slack_contact.py``) and the figures (``demo.py``).

Both start from the hanging team of section 5.1 (3 UAVs) at rest under its hover thrust, with
no disturbance, at 200 Hz; both plants get the same thrusts.

* :func:`slack_and_catch`: UAV 1 is pushed down (thrust ``[0, 0, -push]``) for ``push_time``:
  it falls faster than its attachment point, so its cable goes slack; then it climbs (hover
  thrust + ``climb`` N up) until its cable is taut again and hovers from then on. The MuJoCo
  plant reports tension 0 and the slack flag while the rigid model reports a negative tension.
* :func:`squeeze`: UAVs 2 and 3 (at y = +-0.3 m) are pushed towards each other with
  ``push`` N: in MuJoCo their cylinders collide; the rigid model's point masses pass through
  each other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbf_transport_common.separation import separations
from cbf_transport_sim.cable_model import PayloadCableModel
from cbf_transport_sim.disturbances import ZeroDisturbances
from cbf_transport_sim.plant import Plant, initial_state_hanging

from .compare import PERIOD_NS, system
from .plant import MujocoPlant
from .summary import UAV_UAV


@dataclass
class Record:
    """One scenario, step by step (K control steps; index k = the state after step k).

    Attributes:
        t: (K,) [s].
        mj_tension, ref_tension: (K, N) tensions of the MuJoCo and the rigid plant [N].
        mj_slack: (K, N) the MuJoCo plant's slack flags.
        mj_length: (K, N) the MuJoCo cable lengths |x_i - a_i| [m].
        mj_gap, ref_gap: (K,) horizontal distance of UAV 2's and UAV 3's centres [m].
        ref_d23: (K,) the rigid plant's separation D of the pair (2, 3) (section 4.1) [m].
        contact_depth: (K,) deepest UAV 2-3 contact of the step in MuJoCo [m] (0: none).
        mj: the MuJoCo plant at the end.
    """

    t: np.ndarray
    mj_tension: np.ndarray
    ref_tension: np.ndarray
    mj_slack: np.ndarray
    mj_length: np.ndarray
    mj_gap: np.ndarray
    ref_gap: np.ndarray
    ref_d23: np.ndarray
    contact_depth: np.ndarray
    mj: MujocoPlant


def _pair():
    sysp = system(3)
    hover = PayloadCableModel(sysp).hover_thrust()
    start = initial_state_hanging(sysp)
    return (sysp, hover, MujocoPlant(sysp, ZeroDisturbances(3), PERIOD_NS, 5, start, hover),
            Plant(sysp, ZeroDisturbances(3), PERIOD_NS, 5, start, hover))


def _run(thrust_of, steps: int) -> Record:
    """Step both plants ``steps`` times with ``thrust_of(k, mj, hover)`` and record them."""
    sysp, hover, mj, ref = _pair()
    rows = []
    for k in range(steps):
        u = thrust_of(k, mj, hover)
        mj.step(u)
        ref.step(u)
        xm, xr = mj.uav_positions(), ref.uav_positions()
        d23 = [d for i, j, d, _ in separations(xr, ref.attachment_points_world(), sysp.uav_size,
                                               sysp.uav_thickness) if {i, j} == {2, 3}][0]
        depth = max([c.depth for c in mj.last_contacts if c.kind == UAV_UAV and (c.first, c.second) == (2, 3)],
                    default=0.0)
        rows.append((mj.t, mj.tensions(), ref.tensions(), mj.slack, mj.cable_lengths(),
                     float(np.hypot(*(xm[1, :2] - xm[2, :2]))), float(np.hypot(*(xr[1, :2] - xr[2, :2]))),
                     d23, depth))
    cols = list(zip(*rows))
    return Record(np.array(cols[0]), np.array(cols[1]), np.array(cols[2]), np.array(cols[3]), np.array(cols[4]),
                  np.array(cols[5]), np.array(cols[6]), np.array(cols[7]), np.array(cols[8]), mj)


def slack_and_catch(hover_time: float = 0.1, push_time: float = 0.1, push: float = 10.0, climb: float = 6.0,
                    duration: float = 1.2) -> Record:
    """UAV 1 pushed down, then caught again (see the module docstring); times [s], forces [N]."""
    dt = PERIOD_NS * 1e-9
    k_push, k_climb = round(hover_time / dt), round((hover_time + push_time) / dt)
    caught = []

    def thrust(k, mj, hover):
        u = hover.copy()
        if k_push <= k < k_climb:
            u[0] = [0.0, 0.0, -push]
        elif k >= k_climb and not caught:
            if mj.tensions()[0] > 0.0:
                caught.append(k)
            else:
                u[0, 2] += climb
        return u

    return _run(thrust, round(duration / dt))


def squeeze(push: float = 3.0, duration: float = 1.0) -> Record:
    """UAVs 2 and 3 pushed towards each other (see the module docstring); force [N], time [s]."""
    def thrust(k, mj, hover):
        u = hover.copy()
        u[1, 1] -= push
        u[2, 1] += push
        return u

    return _run(thrust, round(duration / (PERIOD_NS * 1e-9)))
