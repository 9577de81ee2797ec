"""The ``mujoco_plant`` node: the MuJoCo plant (``plant.py``) behind the bridge contract
(docs/bridge_contract.md), served by ``cbf_transport_sim.plant_node.PlantNode`` exactly as the
simulator node serves the rigid-cable plant: the same topics, lockstep and real time, start
handshake and refusal of bad commands. It reads one config section more than the simulator,
``mujoco`` (``MujocoParams``: integrator, solver, soft-constraint settings); the step is the
``simulator`` section's. Run it with ``cbf_launch --plant cbf_transport_mujoco/mujoco_plant`` or
``launch.plant`` in the config (the launcher names every plant node ``simulator``).
"""

from __future__ import annotations

from cbf_transport_common.ros import spin_node
from cbf_transport_sim.plant_node import PlantNode

from .model import MujocoParams
from .plant import MujocoPlant


def make_node() -> PlantNode:
    return PlantNode('mujoco_plant', MujocoPlant.from_params, what='the tendon model',
                     sections={'mujoco': MujocoParams.from_section})


def main(args=None):
    return spin_node(make_node, args)


if __name__ == '__main__':
    raise SystemExit(main())
