"""What this package declares to the rest of the project (``cbf_transport_common.registry``):
the MuJoCo plant, its node ``mujoco_plant``, its in-process constructor and its config section
``mujoco``. Nothing here imports MuJoCo: the registry imports a reader or a constructor only when
it is used."""

from cbf_transport_common.registry import ConfigSection, PlantEntry

PLANT = PlantEntry('mujoco', 'cbf_transport_mujoco', 'mujoco_plant', sections=('mujoco',),
                   in_process='cbf_transport_mujoco.plant:MujocoPlant.from_params',
                   what='cables as tendon length limits (slack), UAV and payload contacts')
SECTION = ConfigSection('mujoco', 'cbf_transport_mujoco.model:MujocoParams.from_section', nodes=('plant',),
                        what='the MuJoCo plant: integrator, solver, soft-constraint settings')
