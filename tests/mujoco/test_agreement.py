"""The MuJoCo plant agrees with the project's plant where the two models agree: cables taut, no contact.

Both plants run side by side in this process from the hanging start for 3 s under thrusts that
keep every cable taut (``mj_cases.taut_thrust``: hover share plus sinusoids) with the
disturbances of section 5.1 on, at 200 Hz. The MuJoCo plant runs at its defaults
(``MujocoParams``: RK4, h = 1 ms, Newton, tolerance 1e-10, cable limits with solref
(2 h, 1) and impedance 0.8 at the limit rising to 0.99). Checked, for 3 and for 4 UAVs:

- x_L within 1e-4 m and every q_i within 1e-4 (and R_L within 1e-4) at every control step;
- the precondition holds: the project's plant's cables stay taut (min tension > 1 N) and the
  MuJoCo plant saw no slack cable and no contact;
- the tension read from the tendon limit's constraint force equals the rigid model's to 0.05 N;
- a lightly loaded cable is taut, not slack: with 7 N less lift on UAV 1 its rigid tension
  dips to 0.1-1 N within 2 s; over those 2 s the MuJoCo plant never reports it slack (no false
  slack from the soft limit), its tension stays within 0.2 N and the motion within 1e-4;
- the check can fail: a MuJoCo model 1 % heavier, or with one attachment point 5 mm off,
  misses the 1e-4 m tolerance.
"""

from __future__ import annotations

import numpy as np
import pytest
from mj_cases import run_pair, system

from cbf_transport_common.system import SystemParams

TOL = 1e-4


@pytest.mark.parametrize('n', [3, 4])
def test_taut_forced_disturbed_motion_agrees(n):
    r = run_pair(n)
    assert r.min_tension_sim > 1.0, 'the forcing must keep every cable of the rigid model taut'
    assert r.mj.slack_steps == 0 and r.mj.contact_steps == 0
    assert r.x_err < TOL, f'x_L differs by {r.x_err:.3g} m'
    assert r.q_err < TOL, f'q_i differs by {r.q_err:.3g}'
    assert r.R_err < TOL, f'R_L differs by {r.R_err:.3g}'
    assert r.tension_err < 0.05, f'tension differs by {r.tension_err:.3g} N'


def test_a_lightly_loaded_cable_stays_taut():
    less_lift = np.zeros((3, 3))
    less_lift[0, 2] = -7.0
    r = run_pair(3, duration=2.0, extra=less_lift)
    assert 0.1 < r.min_tension_sim < 1.0, f'the rigid min tension {r.min_tension_sim:.3g} N is not light'
    assert r.mj.slack_steps == 0 and r.mj.min_tension > 0.0
    assert r.x_err < TOL and r.q_err < TOL
    assert r.tension_err < 0.2, f'tension differs by {r.tension_err:.3g} N'


def _perturbed(n: int, which: str) -> SystemParams:
    s = system(n)
    if which == 'payload_mass':
        return SystemParams(payload_mass=s.payload_mass * 1.01, uav_mass=s.uav_mass, cable_length=s.cable_length,
                            attachment_points=s.attachment_points)
    rho = s.attachment_points.copy()
    rho[0, 0] += 0.005
    return SystemParams(uav_mass=s.uav_mass, cable_length=s.cable_length, attachment_points=rho)


@pytest.mark.parametrize('which', ['payload_mass', 'attachment_point'])
def test_a_wrong_model_breaks_the_agreement(which):
    r = run_pair(3, mj_system=_perturbed(3, which))
    assert max(r.x_err, r.q_err) > TOL, f'{which}: the check did not notice the wrong model'
