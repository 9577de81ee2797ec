"""The measurement-robust and sampled-data margin in the compiled UAV step equals its reference
(``cbf.robust_margin``, checked by sampling in test_robust_margin.py); with no error and no hold it
is zero, and the step is then the paper's row bit for bit."""

import math

import numpy as np
import pytest

from cbf_transport_common.system import SystemParams
from cbf_transport_common.validation import Section
from cbf_transport_control import cbf
from cbf_transport_control import uav_kernels as UK
from cbf_transport_control.params import ControllerParams
from cbf_transport_control.uav_controller import UavController


def _P(eq, ew, th, tilt=True):
    P = np.zeros(UK.P_SIZE)
    P[[UK.P_M, UK.P_L, UK.P_ML]] = 1.0, 1.0, 1.0
    P[[UK.P_TAU, UK.P_GAMMA, UK.P_DELTA, UK.P_ALPHA, UK.P_BETA]] = 0.15, 6.0, 0.5, 6.0, 6.0
    P[[UK.P_EPSQ, UK.P_EPSW, UK.P_EPSA, UK.P_TH, UK.P_TMAX, UK.P_FRATE]] = eq, ew, 0.0, th, 20.0, 50.0
    return P


@pytest.mark.parametrize('tilt', [True, False])
def test_the_compiled_margin_equals_the_reference(tilt):
    rng = np.random.default_rng(3)
    for k in range(200):
        eq, ew, th = rng.uniform(0, 0.01), rng.uniform(0, 0.2), (0.005 if k % 2 else 0.0)
        ang, az = rng.uniform(0, 0.19), rng.uniform(0, 2 * math.pi)
        q = np.array([math.sin(ang) * math.cos(az), math.sin(ang) * math.sin(az), math.cos(ang)])
        w = rng.normal(0, 0.5, 3)
        w -= q * (w @ q)
        U, T = rng.uniform(0, 10), rng.uniform(0, 10)
        c = cbf.RowConstants(barrier='tilt' if tilt else 'hocbf', delta=0.5, bound='tight')
        e = cbf.ErrorBounds(eps_q=eq, eps_omega=ew, tension_cmd=T, hold=th, tension_max=20.0, force_rate=50.0)
        ref = cbf.robust_margin(q, w, U, c, e).total
        a, _, bnd = cbf.row(q, w, c)
        got = UK.robust_margin(tuple(q), tuple(w), U, _P(eq, ew, th, tilt), tilt, T, float(np.linalg.norm(a)), bnd)
        assert got == pytest.approx(ref, rel=1e-12, abs=1e-15)
    assert UK.robust_margin((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), 3.0, _P(0.0, 0.0, 0.0), True, 5.0, 0.0, 0.0) == 0.0


def test_a_margin_of_nothing_leaves_the_step_unchanged():
    system = SystemParams()
    off = ControllerParams.from_section(Section({}, '<test>', 'controller'))
    zero = ControllerParams.from_section(Section({'cbf': {'robust': {'enabled': True, 'eps_q': 0.0, 'eps_omega': 0.0,
                                                                     'sample_period': 0.0}}}, '<test>', 'controller'))
    some = ControllerParams.from_section(Section({'cbf': {'robust': {'enabled': True}}}, '<test>', 'controller'))
    a, b, c = (UavController(1, system, p) for p in (off, zero, some))
    assert a.P[UK.P_MR] == 0.0 and b.P[UK.P_MR] == 1.0
    from test_uav_controller import inputs

    def samples():        # a cable swinging out towards the cone's edge, the desired force further out
        for k in range(40):
            ang, rate = 0.1 + 0.002 * k, 0.4
            q = (math.sin(ang), 0.0, math.cos(ang))
            yield inputs(stamp=k * 5_000_000, q=q, w=(0.0, rate, 0.0), mu=(2.0, 0.0, 6.0), err=0.01)
    rows = {}
    for name, ctrl in (('off', a), ('zero', b), ('some', c)):
        rows[name] = [ctrl.step(*args)[0].thrust for args in samples()]
    assert all(np.array_equal(x, y) for x, y in zip(rows['off'], rows['zero']))
    assert any(not np.array_equal(x, y) for x, y in zip(rows['off'], rows['some']))


def test_the_certified_margin_is_finite_and_capped_however_large_the_input():
    """A margin that does not settle (the hold's bounds grow without end for a large input) is the
    row's relaxation's: the step takes ``MARGIN_CAP``, never inf or NaN (which OSQP refuses)."""
    rng = np.random.default_rng(7)
    capped = 0
    for _ in range(300):
        ang, az = rng.uniform(0, 0.19), rng.uniform(0, 2 * math.pi)
        q = (math.sin(ang) * math.cos(az), math.sin(ang) * math.sin(az), math.cos(ang))
        w = tuple(rng.normal(0, 3.0, 3))
        un = tuple(rng.normal(0, 10.0 ** rng.uniform(0, 3), 3))
        P = _P(rng.uniform(0, 0.05), rng.uniform(0, 0.5), 0.005)
        c = cbf.RowConstants(delta=0.5, bound='tight')
        a, b0, bnd = cbf.row(np.array(q), np.array(w), c)
        M = UK.certified_margin(q, w, un, tuple(a), b0 - bnd, bnd, rng.uniform(0, 50), P, True)
        assert math.isfinite(M) and 0.0 <= M <= UK.MARGIN_CAP, (q, w, un, M)
        capped += M == UK.MARGIN_CAP
    assert capped > 0           # some inputs do reach the cap (the case this test is for)
