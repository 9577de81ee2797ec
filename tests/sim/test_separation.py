"""The separation D of section 4.1 (``cbf_transport_common.separation``).

Hand-computed cases, each to 1e-12: both kinds, the higher UAV first for kind 1, the
threshold |dz| = w, the clamp below the attachment point, pair order and symmetry under
relabelling and mirroring, and the 5.1 hanging geometry (plus the same geometry from the plant).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cbf_transport_common.separation import CABLE_UAV, UAV_UAV, cable_point_at_height, min_separation, separations
from cbf_transport_common.system import SystemParams
from cbf_transport_sim.disturbances import ZeroDisturbances
from cbf_transport_sim.plant import Plant, initial_state_hanging

S, W = 0.2, 0.15
TOL = 1e-12


def _pairs(x, a):
    return separations(np.array(x, dtype=float), np.array(a, dtype=float), S, W)


def test_uav_uav_same_height():
    # 0.5 m apart horizontally: D = 0.5 - s
    (i, j, d, kind), = _pairs([[0, 0, 1], [0.3, 0.4, 1]], [[0, 0, 0], [0.3, 0.4, 0]])
    assert (i, j, kind) == (1, 2, UAV_UAV)
    assert abs(d - 0.3) < TOL


def test_uav_uav_when_heights_differ_by_less_than_w():
    # dz = 0.1 < w: still the UAV-UAV case, the vertical offset is ignored; D = 0.15 - 0.2 < 0
    (i, j, d, kind), = _pairs([[0, 0, 1.1], [0.15, 0, 1.0]], [[0, 0, 0], [0.15, 0, 0]])
    assert (i, j, kind) == (1, 2, UAV_UAV)
    assert abs(d - (-0.05)) < TOL


def test_cable_uav_vertical_cable_higher_first():
    # UAV 1 higher by 0.2 >= w, its cable vertical from (0, 0, 0.2): p = (0, 0, 1.0);
    # UAV 2 0.3 m away horizontally: D = 0.3 - s/2 = 0.2
    x = [[0, 0, 1.2], [0.3, 0, 1.0]]
    a = [[0, 0, 0.2], [0.3, 0, 0.2]]
    (i, j, d, kind), = _pairs(x, a)
    assert (i, j, kind) == (1, 2, CABLE_UAV)
    assert abs(d - 0.2) < TOL
    # relabel: UAV 2 is now the higher one and is listed first
    (i, j, d2, kind), = _pairs(x[::-1], a[::-1])
    assert (i, j, kind) == (2, 1, CABLE_UAV)
    assert abs(d2 - d) < TOL


def test_cable_uav_tilted_cable():
    # cable from (0, 0, 0) to the higher UAV at (1, 0, 1); lower UAV at (0.2, 0.5, 0.5):
    # p = (0.5, 0, 0.5), horizontal distance sqrt(0.3^2 + 0.5^2), D = that - 0.1
    (i, j, d, kind), = _pairs([[1, 0, 1], [0.2, 0.5, 0.5]], [[0, 0, 0], [0.2, 0.5, -0.5]])
    assert (i, j, kind) == (1, 2, CABLE_UAV)
    assert abs(d - (math.hypot(0.3, 0.5) - 0.1)) < TOL


def test_threshold_dz_equal_w_is_cable_uav():
    (_, _, _, kind), = _pairs([[0, 0, W], [0.5, 0, 0.0]], [[0, 0, -1.0], [0.5, 0, -1.0]])  # dz == w exactly
    assert kind == CABLE_UAV


def test_lower_uav_below_the_attachment_point_uses_the_cable_end():
    # the higher UAV's cable starts at z = 0.5, the lower UAV is at z = 0.2: p = the attachment point
    (i, j, d, kind), = _pairs([[1, 0, 1.5], [0, 0.4, 0.2]], [[0.3, 0, 0.5], [0, 0.4, -0.8]])
    assert (i, j, kind) == (1, 2, CABLE_UAV)
    assert abs(d - (math.hypot(0.3, 0.4) - 0.1)) < TOL
    assert np.allclose(cable_point_at_height(np.array([0.3, 0, 0.5]), np.array([1.0, 0, 1.5]), 0.2), [0.3, 0, 0.5])
    # a level cable: p = its lower end by convention
    assert np.allclose(cable_point_at_height(np.array([0.0, 0, 0.5]), np.array([1.0, 0, 0.5]), 0.2), [0, 0, 0.5])


def test_the_5_1_hanging_geometry():
    """x_L = 0, R = I, q_i = e3: UAVs at rho_i + e3, all at 1.2 m: only UAV-UAV pairs,
    D12 = D13 = sqrt(0.8^2 + 0.3^2) - 0.2, D23 = 0.6 - 0.2."""
    sp = SystemParams()
    a = sp.attachment_points
    x = a + np.array([0, 0, 1.0])
    out = separations(x, a, sp.uav_size, sp.uav_thickness)
    assert [(i, j, k) for i, j, _, k in out] == [(1, 2, 0), (1, 3, 0), (2, 3, 0)]
    d = {(i, j): dd for i, j, dd, _ in out}
    assert abs(d[1, 2] - (math.hypot(0.8, 0.3) - 0.2)) < TOL
    assert abs(d[1, 3] - d[1, 2]) < TOL   # mirror symmetry y -> -y
    assert abs(d[2, 3] - 0.4) < TOL
    assert abs(min_separation(out) - 0.4) < TOL
    # the same from the plant's own geometry
    plant = Plant(sp, ZeroDisturbances(), 5_000_000, 5, initial_state_hanging(sp))
    out_p = separations(plant.uav_positions(), plant.attachment_points_world(), sp.uav_size, sp.uav_thickness)
    assert all(abs(p[2] - q[2]) < TOL and p[:2] == q[:2] and p[3] == q[3] for p, q in zip(out, out_p))


def test_pair_order_and_symmetry_under_relabelling():
    rng = np.random.default_rng(5)
    x = rng.uniform(-1, 1, size=(5, 3))
    x[:, 2] = rng.choice([1.0, 1.05, 1.3, 1.6], size=5)
    a = x + rng.uniform(-0.3, 0.3, size=(5, 3)) - np.array([0, 0, 1.0])
    out = _pairs(x, a)
    assert [tuple(sorted(p[:2])) for p in out] == [(i, j) for i in range(1, 6) for j in range(i + 1, 6)]
    for i, j, _, kind in out:
        if kind == CABLE_UAV:
            assert x[i - 1, 2] > x[j - 1, 2]
        else:
            assert i < j
    perm = rng.permutation(5)
    out_p = _pairs(x[perm], a[perm])
    by_pair = {frozenset((i, j)): (d, k) for i, j, d, k in out}
    for i, j, d, k in out_p:
        d0, k0 = by_pair[frozenset((perm[i - 1] + 1, perm[j - 1] + 1))]
        assert k == k0 and abs(d - d0) < TOL


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match=r'\(N, 3\)'):
        separations(np.zeros((3, 2)), np.zeros((3, 2)), S, W)
    with pytest.raises(ValueError):
        separations(np.zeros((3, 3)), np.zeros((2, 3)), S, W)
