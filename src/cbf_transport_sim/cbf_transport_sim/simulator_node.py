"""The simulator node: the project's rigid-cable plant (``plant.py``) behind the bridge contract
(docs/bridge_contract.md), served by ``plant_node.PlantNode``."""

from __future__ import annotations

from cbf_transport_common.ros import spin_node

from .plant import Plant
from .plant_node import PlantNode


def make_node() -> PlantNode:
    return PlantNode('simulator', Plant.from_params)


def main(args=None):
    return spin_node(make_node, args)


if __name__ == '__main__':
    raise SystemExit(main())
