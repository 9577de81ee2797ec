"""The RK4-with-projection integrator and the plant's time stepping over whole trajectories.

What is checked, with the tolerance of each check:
- free fall from rest with u = 0 for 2 s: x_L = -g t^2/2 e3, v_L = -g t e3, and q, omega, R,
  Omega unchanged (1e-9);
- energy conserved over 10 s (h = 2 ms, no disturbances):
  (a) free fall (u = 0) of the swinging, spinning system: E = kinetic + gravity, drift < 1e-8 J
      (E ~ 50 J at the start, the falling system's kinetic energy grows to ~2e4 J);
  (b) a constant vertical force field u_i = (m_i + m_L/3) g e3 (it does work; its potential is
      -u_i . x_i): E - sum u_i . x_i, drift < 1e-8 J (internal kinetic energy ~2 J);
- |q_i| = 1, q_i . omega_i = 0, det R = 1, R^T R = I to 1e-9 at every control step of a 5 s
  disturbed, spinning, wobbly-thrust run;
- convergence order on a smooth trajectory (constant thrust, disturbances on, 1 s): error vs a
  16x finer reference for h = 1/50 .. 1/400 s; every observed order in [3.7, 4.3] (RK4: 4);
- disturbances sampled at t, t + h/2, t + h of each step, thrust held over the step;
- several steps, or several pieces of steps with their own thrusts and lags, in one kernel call
  give what the single steps give;
- cross-check against the independent Lagrange-multiplier model over 3 s (swinging cables,
  spinning payload, 5.1 disturbances, thrust changing every 5 ms, 2.5 ms steps in both):
  positions, velocities, attitude, cable directions and rates agree to 1e-6, tensions to 1e-5 N.
"""

from __future__ import annotations

import numpy as np
from independent_model import MultibodyModel, rot_to_quat
from sim_cases import swinging_state, wobbly_thrust

from cbf_transport_common.system import SystemParams
from cbf_transport_sim.disturbances import PaperDisturbances, ZeroDisturbances
from cbf_transport_sim.integrator import RK4Integrator
from cbf_transport_sim.plant import Plant, initial_state_hanging

E3 = np.array([0.0, 0.0, 1.0])


def test_free_fall_keeps_the_geometry(system):
    """2 s of u = 0 from the hanging rest state (200 Hz, 5 substeps): tolerance 1e-9."""
    s0 = initial_state_hanging(system)
    plant = Plant(system, ZeroDisturbances(), 5_000_000, 5, s0)
    for _ in range(400):
        plant.step(np.zeros((3, 3)))
    t = plant.t
    assert plant.stamp_ns == 2_000_000_000
    s = plant.state
    g = system.gravity
    assert np.max(np.abs(s.x + 0.5 * g * t * t * E3)) < 1e-9
    assert np.max(np.abs(s.v + g * t * E3)) < 1e-9
    assert np.max(np.abs(s.q - s0.q)) < 1e-9
    assert np.max(np.abs(s.omega)) < 1e-9
    assert np.max(np.abs(s.Omega)) < 1e-9
    assert np.max(np.abs(s.R - np.eye(3))) < 1e-9
    assert np.max(np.abs(plant.tensions())) < 1e-9


def _energy_drift(model, u, seconds=10.0, h=0.002):
    """Largest |E(t) - E(0)| of the field-corrected energy E - sum u_i . x_i along the run."""
    integ = RK4Integrator(model)
    zero = ZeroDisturbances(model.n)
    y = integ.pack(swinging_state())

    def e(y):
        s = integ.view(y)
        return model.energy(s) - float(np.sum(u * model.uav_positions(s)))

    e0 = e(y)
    drift = 0.0
    for k in range(int(round(seconds / h))):
        y, _ = integ.step_flat(y, u, zero, k * h, h)
        if k % 25 == 0:
            drift = max(drift, abs(e(y) - e0))
    return max(drift, abs(e(y) - e0)), integ.view(y)


def test_energy_conserved_in_free_fall(model):
    """(a) u = 0: gravity only does work, and it is in E. Drift < 1e-8 J over 10 s."""
    drift, s = _energy_drift(model, np.zeros((3, 3)))
    assert s.x[2] < -400.0            # it really fell (about g t^2 / 2 = 490 m)
    assert np.linalg.norm(s.Omega) > 0.1  # and kept spinning
    assert drift < 1e-8


def test_energy_conserved_in_a_constant_force_field(system, model):
    """(b) u_i = (m_i + m_L/3) g e3, constant: conservative with potential -u_i . x_i
    (the split is not the static one, so the payload pitches and the cables swing).
    Drift of E - sum u_i . x_i < 1e-8 J over 10 s."""
    u = np.zeros((3, 3))
    u[:, 2] = (system.uav_mass + system.payload_mass / 3.0) * system.gravity
    drift, s = _energy_drift(model, u)
    assert drift < 1e-8


def test_constraints_hold_through_a_long_disturbed_spinning_run(system, model):
    """5 s, 5.1 disturbances, wobbly thrust, spinning start: every control step on the manifold
    to 1e-9 (|q_i| - 1, q_i . omega_i, det R - 1, R^T R - I)."""
    plant = Plant(system, PaperDisturbances(), 5_000_000, 5, swinging_state())
    worst = 0.0
    for _ in range(1000):
        plant.step(wobbly_thrust(model, plant.t))
        worst = max(worst, max(plant.constraint_errors().values()))
    assert np.linalg.norm(plant.state.Omega) > 0.5   # it did spin
    assert worst < 1e-9


def test_convergence_order_is_four(model):
    """Constant thrust (not the hover one), 5.1 disturbances, swinging start, 1 s: max-abs error of
    the flat state vs a reference with h = 1/1600 s for h = 1/50, 1/100, 1/200, 1/400 s. Observed
    orders log2(e(h)/e(h/2)) all in [3.7, 4.3]; the finest error < 1e-8."""
    integ = RK4Integrator(model)
    dist = PaperDisturbances()
    u = model.hover_thrust() + np.array([[1.0, 0.0, 2.0], [-0.5, 0.0, -1.0], [0.8, 0.0, 0.5]])

    def run(steps):
        h = 1.0 / steps
        y = integ.pack(swinging_state())
        for k in range(steps):
            y, _ = integ.step_flat(y, u, dist, k * h, h)
        return y

    ref = run(1600)
    err = np.array([np.max(np.abs(run(n) - ref)) for n in (50, 100, 200, 400)])
    orders = np.log2(err[:-1] / err[1:])
    assert np.all(orders > 3.7) and np.all(orders < 4.3), (err, orders)
    assert err[-1] < 1e-8


def test_inputs_zero_order_hold_and_stage_times(model):
    """One step from t = 0.3 with h = 0.01: the disturbance is called at 0.3, 0.305, 0.31 (the
    mid-point once, for stages 2 and 3), and a plant period calls the integrator with the held u."""
    calls = []

    def dist(t):
        calls.append(t)
        return np.zeros(3), np.zeros((3, 3)), np.zeros(3)

    integ = RK4Integrator(model)
    integ.step(swinging_state(), model.hover_thrust(), dist, 0.3, 0.01)
    assert calls == [0.3, 0.3 + 0.005, 0.3 + 0.01]
    # the plant: one kernel call for its 5 substeps of 1 ms from stamp 0, thrust held, the
    # disturbance sampled at each substep's t, t + h/2, t + h
    seen = []

    class Spy(RK4Integrator):
        def steps_flat(self, y, u, disturbances, t0, h, steps):
            seen.append((t0, h, steps, u.copy()))
            return super().steps_flat(y, u, disturbances, t0, h, steps)

    calls.clear()
    plant = Plant(SystemParams(), dist, 5_000_000, 5, swinging_state())
    plant.integrator = Spy(plant.model)
    u = model.hover_thrust()
    plant.step(u)
    assert len(seen) == 1 and seen[0][:3] == (0.0, 0.001, 5) and np.array_equal(seen[0][3], u)
    expect = [round(j * 0.001 + o, 12) for j in range(5) for o in (0.0, 0.0005, 0.001)]
    assert [round(t, 12) for t in calls] == expect


def test_several_steps_in_one_call_are_the_single_steps_exactly(model):
    """``steps_flat`` (one kernel call for k steps) gives bit for bit what k ``step_flat`` calls
    give, with the 5.1 disturbances and a spinning start."""
    integ = RK4Integrator(model)
    dist = PaperDisturbances()
    y0 = integ.pack(swinging_state())
    u = model.hover_thrust() + 0.3
    y, tmin = y0, np.inf
    for j in range(5):
        y, tm = integ.step_flat(y, u, dist, 0.7 + j * 0.002, 0.002)
        tmin = min(tmin, tm)
    y5, tm5 = integ.steps_flat(y0, u, dist, 0.7, 0.002, 5)
    assert np.array_equal(np.asarray(y5), np.asarray(y)) and tm5 == tmin
    y1, tm1 = integ.steps_flat(y0, u, dist, 0.7, 0.002, 1)
    assert np.array_equal(np.asarray(y1), np.asarray(integ.step_flat(y0, u, dist, 0.7, 0.002)[0]))


def test_pieces_in_one_call_are_one_steps_call_per_piece(model):
    """``pieces_flat`` (three pieces of different steps and thrusts, one kernel call) gives what
    one ``steps_flat`` call per piece gives with ``actuators.LaggedDisturbances`` of the piece's
    start on no other disturbance: to 1e-13 with a 30 ms lag (the lag's exponentials are the
    same up to rounding of their arguments), bit for bit without a lag."""
    from cbf_transport_sim.actuators import LaggedDisturbances

    integ = RK4Integrator(model)
    zero = ZeroDisturbances()
    y0 = integ.pack(swinging_state())
    hover = model.hover_thrust()
    rng = np.random.default_rng(5)
    pieces = [(0.0007, 3, hover + rng.normal(size=(3, 3)), rng.normal(size=(3, 3))),
              (0.001, 5, hover + rng.normal(size=(3, 3)), rng.normal(size=(3, 3))),
              (0.0004, 1, hover + rng.normal(size=(3, 3)), rng.normal(size=(3, 3)))]
    for lag in (0.03, 0.0):
        y, t, tmin = y0, 0.2, np.inf
        for h, steps, u, dev in pieces:
            dist = LaggedDisturbances(zero, t, dev, lag) if lag > 0.0 else zero
            y, tm = integ.steps_flat(y, u, dist, t, h, steps)
            t, tmin = t + h * steps, min(tmin, tm)
        yp, tp = integ.pieces_flat(y0, pieces, lag)
        if lag > 0.0:
            assert np.max(np.abs(np.asarray(yp) - np.asarray(y))) < 1e-13 and abs(tp - tmin) < 1e-9
            assert np.max(np.abs(np.asarray(integ.pieces_flat(y0, pieces, 0.0)[0]) - np.asarray(y))) > 1e-6
        else:
            assert np.array_equal(np.asarray(yp), np.asarray(y)) and tp == tmin


def test_matches_the_independent_lagrange_multiplier_model(system, model):
    """3 s, 600 control periods of 5 ms (thrust changes every period, held in between), 2 RK4
    substeps of 2.5 ms in both models, 5.1 disturbances, swinging and spinning start.

    The plant (eqs. 1-5, embedded RK4 + projection) against the independent model (Newton-Euler
    + Lagrange multipliers + Baumgarte, quaternion attitude, RK4). Both have O(h^4) errors; their
    difference at the end is ~1e-8 at this step. Tolerance: 1e-6 on x_L, v_L, R, Omega, x_i, v_i,
    q_i, omega_i (each max-abs); 1e-5 N on the tensions (the KKT tension also carries the
    Baumgarte term); the KKT model's own cable-length drift < 1e-7 m."""
    s0 = swinging_state()
    dist = PaperDisturbances()
    plant = Plant(system, dist, 5_000_000, 2, s0)
    mb = MultibodyModel(system.gravity, system.payload_mass, system.payload_inertia, system.uav_mass,
                        system.cable_length, system.attachment_points)
    y = mb.pack({'xL': s0.x, 'vL': s0.v, 'p': rot_to_quat(s0.R), 'Om': s0.Omega,
                 'X': model.uav_positions(s0), 'V': model.uav_velocities(s0)})
    h = 0.0025
    for k in range(600):
        t = k * 0.005
        u = wobbly_thrust(model, t)
        plant.step(u)
        for j in range(2):
            y = mb.step(y, u, dist, t + j * h, h)
    st = mb.unpack(y)
    R, q, om = mb.cable_coordinates(st)
    s = plant.state
    # the motion is not trivial: the payload travelled, spun up and the cables swung
    assert np.linalg.norm(s.x - s0.x) > 1.0
    assert np.linalg.norm(s.Omega) > 1.0
    assert np.max(np.degrees(np.arccos(np.clip(s.q[:, 2], -1, 1)))) > 10.0
    assert plant.min_tension > 0.0     # taut throughout: the rigid-cable model is valid here
    tol = 1e-6
    print('plant vs KKT model, max-abs differences:',
          {k: float(np.max(np.abs(a - b))) for k, a, b in [('x', s.x, st['xL']), ('v', s.v, st['vL']), ('R', s.R, R),
                                                            ('Omega', s.Omega, st['Om']), ('q', s.q, q), ('omega', s.omega, om)]})
    assert np.max(np.abs(s.x - st['xL'])) < tol
    assert np.max(np.abs(s.v - st['vL'])) < tol
    assert np.max(np.abs(s.R - R)) < tol
    assert np.max(np.abs(s.Omega - st['Om'])) < tol
    assert np.max(np.abs(s.q - q)) < tol
    assert np.max(np.abs(s.omega - om)) < tol
    assert np.max(np.abs(plant.uav_positions() - st['X'])) < tol
    assert np.max(np.abs(model.uav_velocities(s) - st['V'])) < tol
    assert mb.constraint_violation(st) < 1e-7   # the KKT model only stabilises its constraints (Baumgarte)
    assert np.max(np.abs(plant.tensions() - mb.tensions(st, plant.last_thrust, dist(plant.t)))) < 1e-5
