"""What the MuJoCo plant reports about a control period beyond the project's messages:
contacts and the per-step summary (``MujocoPlant.last_contacts``, ``MujocoPlant.report()``), the
status line of the contacts and the energy."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbf_transport_common.states import stamp_to_seconds

UAV_UAV = 'uav-uav'
UAV_PAYLOAD = 'uav-payload'
CABLE_UAV = 'cable-uav'


@dataclass(frozen=True)
class Contact:
    """One touching pair in a control period.

    ``kind`` is :data:`UAV_UAV` (``first`` < ``second``, both 1-based UAV indices),
    :data:`UAV_PAYLOAD` (``first`` the UAV, ``second`` = 0, the payload) or :data:`CABLE_UAV`
    (``first`` the cable's UAV, ``second`` the UAV it passes through). ``depth`` is the deepest
    penetration seen [m] (>= 0).
    """

    kind: str
    first: int
    second: int
    depth: float

    def __str__(self) -> str:
        """E.g. ``UAV 2 - UAV 3 (1.5 mm)``, ``UAV 1 - payload (0.3 mm)``, ``cable 1 through UAV 2 (4.0 mm)``."""
        what = {UAV_UAV: f'UAV {self.first} - UAV {self.second}', UAV_PAYLOAD: f'UAV {self.first} - payload',
                CABLE_UAV: f'cable {self.first} through UAV {self.second}'}.get(self.kind, self.kind)
        return f'{what} ({1e3 * self.depth:.1f} mm)'


@dataclass(frozen=True)
class StepReport:
    """What the plant knows after a control period beyond the project's messages.

    Attributes:
        stamp_ns: plant time [ns].
        tension: (N,) cable tensions at the current state [N] (>= 0; 0 = slack).
        slack: (N,) bool, the cable is slack at the current state (released cables: True).
        length: (N,) distance from attachment point to UAV centre [m].
        stretch: (N,) ``length - l_i`` [m]: > 0 is the soft limit's stretch of a taut cable.
        min_tension: smallest tension of an attached cable in the period [N] (+inf before the first step).
        slack_in_period: some attached cable was slack at the end of some MuJoCo step of the period.
        contacts: every :class:`Contact` of the period.
        cable_uav_distance: (N, N) signed distance of cable i to UAV j at the current state [m]
            (``proximity.cable_uav_distances``; the diagonal and released UAVs are +inf).
    """

    stamp_ns: int
    tension: np.ndarray
    slack: np.ndarray
    length: np.ndarray
    stretch: np.ndarray
    min_tension: float
    slack_in_period: bool
    contacts: tuple
    cable_uav_distance: np.ndarray


def contact_line(first_contact, contact_steps: int, max_penetration: float) -> str:
    """One line for ``/plant/status``: how many control periods had a contact, the first one (its
    plant time and pair: ``first_contact = (stamp_ns, Contact)``) and the deepest penetration [m];
    '' while there was none."""
    if first_contact is None:
        return ''
    stamp, c = first_contact
    return (f'contact in {contact_steps} step(s), first at t = {stamp_to_seconds(stamp):.3f} s: {c}; '
            f'deepest {1e3 * max_penetration:.1f} mm')


def system_energy(system, x_l, v_l, om, x, v, m) -> float:
    """Kinetic + gravitational energy [J] of the payload (``x_l``, ``v_l``, body rate ``om``) and
    the UAVs at ``x``, ``v`` (N, 3) with masses ``m`` (N,) (0 for a released one); the zero of the
    potential at height 0 (``PayloadCableModel.energy``'s definition)."""
    kin = 0.5 * system.payload_mass * float(v_l @ v_l) + 0.5 * float(om @ np.asarray(system.payload_inertia) @ om) \
        + 0.5 * float(np.sum(m * np.einsum('ij,ij->i', v, v)))
    return kin + system.gravity * (system.payload_mass * float(x_l[2]) + float(m @ x[:, 2]))
