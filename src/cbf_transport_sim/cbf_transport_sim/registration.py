"""What this package declares to the rest of the project (``cbf_transport_common.registry``):
the rigid-cable plant, its node ``simulator_node`` and its in-process constructor. Its config
sections (``simulator``, ``initial``, ``disturbances``) are the scenario's core sections."""

from cbf_transport_common.registry import PlantEntry

PLANT = PlantEntry('rigid', 'cbf_transport_sim', 'simulator_node', sections=(),
                   in_process='cbf_transport_sim.plant:Plant.from_params',
                   what='rigid cables and point-mass UAVs (eqs. 1-5), RK4 on the manifold')
