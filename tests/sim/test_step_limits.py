"""The numbers behind the step and rate checks (``step_limits.py``): the estimate of the fastest
mode against the linearised plant, the RK4 error per period against RK4 itself and against the
plant, and the sampled loop's stability against its closed form."""

import math

import numpy as np
import pytest

from cbf_transport_common.system import SystemParams
from cbf_transport_sim import step_limits as sl
from cbf_transport_sim.cable_model import PayloadCableModel
from cbf_transport_sim.disturbances import ZeroDisturbances
from cbf_transport_sim.integrator import RK4Integrator
from cbf_transport_sim.plant import Plant, initial_state_hanging

FOUR = np.array([[0.4, 0.3, 0.2], [-0.4, 0.3, 0.2], [-0.4, -0.3, 0.2], [0.4, -0.3, 0.2]])
SYSTEMS = {
    'paper': SystemParams(),
    'short cables': SystemParams(cable_length=np.full(3, 0.5)),
    'light uavs': SystemParams(uav_mass=np.full(3, 0.3)),
    'heavy payload': SystemParams(payload_mass=5.0),
    'tiny and short': SystemParams(uav_mass=np.full(3, 0.05), cable_length=np.full(3, 0.2)),
    'large inertia': SystemParams(payload_inertia=np.diag([1.0, 1.0, 1.0])),
    'four uavs': SystemParams(uav_mass=np.ones(4), cable_length=np.array([1.0, 0.8, 1.2, 1.0]), attachment_points=FOUR),
    'mixed': SystemParams(uav_mass=np.array([0.5, 1.5, 1.0]), cable_length=np.array([0.6, 1.4, 1.0])),
}


def linearised_fastest(s: SystemParams) -> float:
    """Largest |eigenvalue| of the plant's Jacobian at hover (finite differences)."""
    model = PayloadCableModel(s)
    it = RK4Integrator(model)
    y0 = it.pack(initial_state_hanging(s))
    u = model.hover_thrust()
    d = (np.zeros(3), np.zeros((s.n, 3)), np.zeros(3))
    f0 = it.derivative(y0, u, d)[0]
    jac = np.zeros((len(y0), len(y0)))
    for k in range(len(y0)):
        y = y0.copy()
        y[k] += 1e-7
        jac[:, k] = (it.derivative(y, u, d)[0] - f0) / 1e-7
    return float(np.max(np.abs(np.linalg.eigvals(jac))))


@pytest.mark.parametrize('name', SYSTEMS)
def test_the_estimate_follows_the_plant_s_fastest_mode(name):
    s = SYSTEMS[name]
    est = max(float(np.max(sl.cable_frequencies(s))), sl.pendulum_frequency(s))
    assert 0.85 <= est / linearised_fastest(s) <= 1.2, (name, est)


def test_rk4_error_per_period_is_rk4s():
    w = 3.0
    f = lambda y: np.array([-w * y[1], w * y[0]])    # noqa: E731  (x' = -w y, y' = w x)
    for steps in (4, 8, 16, 60):                     # w h = 2 pi / steps: whole periods
        h = 2.0 * math.pi / steps / w
        y = np.array([1.0, 0.0])
        for _ in range(steps):
            k1 = f(y)
            k2 = f(y + 0.5 * h * k1)
            k3 = f(y + 0.5 * h * k2)
            k4 = f(y + h * k3)
            y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        assert abs(np.hypot(*(y - [1.0, 0.0])) - sl.rk4_error_per_period(w * h)) < 1e-12, steps
    assert sl.rk4_error_per_period(0.05) == pytest.approx(2 * math.pi * 0.05 ** 4 / 120, rel=0.01)
    h = sl.max_rk4_step(10.0)
    assert sl.rk4_error_per_period(10.0 * h) == pytest.approx(sl.RK4_TOLERANCE, rel=1e-6)


def test_the_plant_s_error_is_what_the_rule_predicts():
    """A stiff team (20 g UAVs on 30 cm cables, fastest mode ~40 rad/s) integrated open loop over one
    period of that mode: the plant's error against a fine step is the predicted one (within 2x
    from above, a tenth from below) where it matters, and shrinks as h^4."""
    s = SystemParams(uav_mass=np.full(3, 0.02), cable_length=np.full(3, 0.3))
    u = PayloadCableModel(s).hover_thrust()
    w = float(np.max(sl.cable_frequencies(s)))
    period = 2.0 * math.pi / w

    def run(h):
        st = initial_state_hanging(s)
        q = st.q.copy()
        q[0] = np.array([0.05, 0.02, 1.0]) / math.hypot(0.05, 0.02, 1.0)
        p = Plant(s, ZeroDisturbances(3), int(round(h * 1e9)), 1,
                  type(st)(st.x, st.v, st.R, st.Omega, q, st.omega), u)
        for _ in range(int(round(period / h))):
            p.step(u)
        return np.concatenate([p.state.q.ravel(), p.state.omega.ravel() / w])

    ref = run(period / 2048)
    errs = []
    for k in (12, 16, 24):
        h = period / k
        err = float(np.max(np.abs(run(h) - ref))) / 0.05          # relative to the 0.05 tilt
        pred = sl.rk4_error_per_period(w * h)
        assert 0.1 * pred <= err <= 2.0 * pred, (k, err, pred)
        errs.append(err)
    assert errs[0] / errs[2] == pytest.approx(2.0 ** 4, rel=0.3)


@pytest.mark.parametrize('k_p, k_d', [(30.0, 10.0), (6.0, 5.0), (19.2, 10.3), (100.0, 2.0), (1.0, 20.0)])
def test_the_sampled_loop_is_stable_up_to_its_closed_form(k_p, k_d):
    """Jury's test on ``z^2 - (2 - k_d T - k_p T^2/2) z + (1 - k_d T + k_p T^2/2)``:
    stable exactly for ``T < min(2 / k_d, 2 k_d / k_p)``."""
    t_max = min(2.0 / k_d, 2.0 * k_d / k_p)
    assert sl.max_sampling_period(k_p, k_d) == pytest.approx(t_max, rel=1e-6)
    assert sl.sampled_radius(k_p, k_d, 0.99 * t_max) < 1.0 < sl.sampled_radius(k_p, k_d, 1.01 * t_max)
    assert sl.loop_frequency(k_p, k_d) == pytest.approx(max(abs(np.roots([1.0, k_d, k_p]))))
