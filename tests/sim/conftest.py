"""Fixtures of the plant tests: the 5.1 system and its model (the cases are in sim_cases.py)."""

import pytest

from cbf_transport_common.system import SystemParams
from cbf_transport_sim.cable_model import PayloadCableModel


@pytest.fixture
def system() -> SystemParams:
    """The system of section 5.1 (three UAVs)."""
    return SystemParams()


@pytest.fixture
def model(system) -> PayloadCableModel:
    """Eqs. (1)-(5) for ``system``."""
    return PayloadCableModel(system)
