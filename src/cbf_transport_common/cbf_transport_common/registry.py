"""Extension points: plants and config sections that packages declare themselves (no rclpy).

A package adds a plant (a node honouring docs/bridge_contract.md) or a config section of its own
by naming an object in its ``setup.cfg``, under the Python entry-point groups

* ``cbf_transport.plants`` -- a :class:`PlantEntry`: the plant's node, its config sections and,
  optionally, how to build it in process;
* ``cbf_transport.config_sections`` -- a :class:`ConfigSection`: a section of the scenario file,
  its reader and the nodes that get it as ROS parameters.

The scenario reader (``cbf_transport_scenario``) and the in-process loop look them up here, so a
third plant, or a new node with settings of its own, adds itself without touching either:

.. code-block:: ini

    [options.entry_points]
    cbf_transport.plants =
        myplant = my_package.registration:PLANT
    cbf_transport.config_sections =
        myplant = my_package.registration:SECTION

The objects are small: a reader or a factory is named by a ``'module:attribute'`` string and
imported only when used, so listing the registry imports no plant.
"""

from __future__ import annotations

import functools
import importlib
import importlib.metadata
from dataclasses import dataclass

PLANTS_GROUP = 'cbf_transport.plants'
SECTIONS_GROUP = 'cbf_transport.config_sections'


def load_attribute(ref: str):
    """The object ``'package.module:name.attr'`` names."""
    module, _, attr = ref.partition(':')
    obj = importlib.import_module(module)
    for part in attr.split('.') if attr else ():
        obj = getattr(obj, part)
    return obj


@dataclass(frozen=True)
class ConfigSection:
    """A section of the scenario file declared by a package.

    ``reader``: ``'module:callable'`` taking a ``validation.Section`` and returning the checked
    settings object (e.g. ``'my_package.model:MyParams.from_section'``); ``nodes``: the roles of
    the nodes that get the section as ROS parameters (``plant``, ``allocator``, ``uav``,
    ``visualizer``, ``estimator``).
    """

    name: str
    reader: str
    nodes: tuple[str, ...] = ()
    what: str = ''

    def read(self, sec):
        return load_attribute(self.reader)(sec)


@dataclass(frozen=True)
class PlantEntry:
    """A plant: ``package``/``executable`` is its node (``launch.plant``); ``sections`` the config
    sections only it reads (declared as :class:`ConfigSection` too); ``in_process``, if given,
    ``'module:callable'`` building the plant object for the in-process loop from a checked
    scenario (``make(cfg)``; the rigid plant's interface: ``observe_into``, ``step``, ...)."""

    name: str
    package: str
    executable: str
    sections: tuple[str, ...] = ()
    in_process: str = ''
    what: str = ''

    def factory(self):
        """The in-process constructor (``None`` if the plant only runs as a node)."""
        return load_attribute(self.in_process) if self.in_process else None


def _group(group: str) -> dict:
    out = {}
    for ep in sorted(importlib.metadata.entry_points(group=group), key=lambda e: e.name):
        obj = ep.load()
        if obj.name != ep.name:
            raise ValueError(f'entry point {ep.name} = {ep.value} of group {group} names an object called '
                             f'{obj.name!r}: the two names must agree')
        if obj.name in out:
            raise ValueError(f'two packages declare {obj.name!r} in entry-point group {group}')
        out[obj.name] = obj
    return out


@functools.lru_cache(maxsize=1)
def config_sections() -> dict[str, ConfigSection]:
    """Every declared :class:`ConfigSection`, by section name."""
    return _group(SECTIONS_GROUP)


@functools.lru_cache(maxsize=1)
def plants() -> dict[str, PlantEntry]:
    """Every declared :class:`PlantEntry`, by name."""
    return _group(PLANTS_GROUP)


def plant_of(package: str, executable: str) -> PlantEntry | None:
    """The declared plant whose node is ``package``/``executable`` (None: not a declared plant,
    e.g. a bridge outside the workspace)."""
    for p in plants().values():
        if (p.package, p.executable) == (package, executable):
            return p
    return None
