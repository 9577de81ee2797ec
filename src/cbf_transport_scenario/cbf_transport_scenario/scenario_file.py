"""The scenario file: one YAML file in ``config/`` describes a whole run.

Sections and who reads them (each by its schema, a dataclass read by ``schema.read``, so the
launcher checks the whole file before any node starts and every error names the file, the key
and the fix; then the rules across sections of ``scenario_rules.py``; the file itself is read
by ``yamlfile.load_text``: YAML 1.2 scalars, no duplicate keys):

=============== ===================================== =========================================
section         reader                                nodes that get it as ROS parameters
=============== ===================================== =========================================
``run``         :class:`RunParams` (here)             launcher; ``graph.*`` of every node
``system``      ``SystemParams``                      simulator; allocator and UAV nodes get it
                                                      through ``mismatch``
``mismatch``    ``ModelMismatch``                     allocator, UAV nodes (as their ``system``)
``initial``     ``InitialConditions``                 simulator
``disturbances````DisturbanceSettings``               simulator
``simulator``   ``PlantParams``                       simulator
``actuators``   ``ActuatorParams`` (the UAVs' force   simulator (both plants)
                limits and lag)
``sensors``     ``SensorParams`` (motion capture)     simulator; with ``enabled`` the launcher
                                                      starts the estimator (``estimator``
                                                      section, declared by its package)
``mujoco``      ``MujocoParams`` (MuJoCo plant)       simulator (only the MuJoCo plant reads it)
``trajectory``  ``trajectory_from_section`` (a       allocator
                schema per ``type``; read last)
``controller``  ``ControllerParams``                  allocator, UAV nodes
``launch``      :class:`LaunchParams` (here)          launcher
``faults``      :class:`FaultParams` (here)           launcher (kills); ``graph.*`` of every node
``outcome``     :class:`OutcomeParams` (here)         the analysis (when a run is lost, left a
                                                      cone, tracked)
=============== ===================================== =========================================

Sections declared by other packages (``cbf_transport_common.registry``, entry-point group
``cbf_transport.config_sections``) are read the same way, by their own reader, and go to the
nodes they name: ``mujoco`` (the MuJoCo plant: ``cbf_transport_mujoco``), ``visualizer`` (the 3D
view: ``cbf_transport_viz``). The scenario reader imports none of those packages.

The plant (simulator node, in-process plant) integrates the true ``system``; the controllers get
``ScenarioConfig.controller_system``, the ``system`` with the errors of the ``mismatch`` section
(the same object when there are none), as their ``system.*`` parameters.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from cbf_transport_common.graph import FaultSettings, GraphParams
from cbf_transport_common.mismatch import ModelMismatch, system_section
from cbf_transport_common.paramfile import merge, set_dotted, trace_to_params
from cbf_transport_common.registry import config_sections
from cbf_transport_common.schema import Schema, read, section, spec
from cbf_transport_common.system import SystemParams
from cbf_transport_common.topics import COMMAND_LAYOUTS
from cbf_transport_common.validation import ConfigError, Section
from cbf_transport_common.yamlfile import load_text, load_value

from .rules import RULES, WARNINGS


@dataclass(frozen=True)
class RunParams(Schema):
    """The ``run`` section: what one run does."""

    duration: float = spec(20.0, lo=0.0, lo_open=True, what='plant seconds to run, e.g. 20')
    min_duration: float = spec(0.0, lo=0.0, what=(
        'the shortest run that still shows what the scenario is about (e.g. a fault and what follows), '
        'in plant seconds: CBF_MAX_DURATION never shortens the run below it'))
    record: bool = spec(True, what='write a rosbag of every topic')
    storage: str = spec('mcap', choices=('mcap', 'sqlite3'), what='bag storage')
    flush_interval: float = spec(1.0, lo=0.0, lo_open=True, what=(
        'wall seconds between bag flushes; at most this much is lost if the recorder is killed'))
    discovery_timeout: float = spec(30.0, lo=0.0, lo_open=True, what='wall seconds to wait for every node')
    window_start: float = spec(5.0, lo=0.0, what='metrics window starts at this plant time, in s')
    telemetry_decimation: int = spec(1, lo=1, hi=1_000_000, what=(
        'control steps between two telemetry messages (safety and allocator status); 1 = every step'))
    viz_rate: float = spec(30.0, lo=0.0, hi=10_000.0, what=(
        'Hz of plant time of the team state sent to the live 3D view (only while something '
        'subscribes); 0 = off'))


@dataclass(frozen=True)
class OutcomeParams(Schema):
    """The ``outcome`` section: the one set of thresholds by which every tool (``cbf_analyze``, the
    in-process run, the sweeps, the studies) judges a run (``cbf_transport_analysis.metrics.verdict``)."""

    lost_barrier: float = spec(-0.9, lo=-2.0, hi=0.0, what=(
        'a cable whose barrier h falls below this (about the horizontal) means the run is lost'))
    lost_error: float = spec(1.0, lo=0.0, lo_open=True, what=(
        'a payload position error above this many metres after run.window_start means the run is lost'))
    cone_tolerance: float = spec(1.0e-3, lo=0.0, hi=0.1, what=(
        'a cable with h below -cone_tolerance has left its cone (the tolerance of the numerics)'))
    tracking_error: float = spec(0.3, lo=0.0, lo_open=True, what=(
        'the run tracked its path when the largest position error after run.window_start is at most '
        'this many metres'))


@dataclass(frozen=True)
class NodeSpec(Schema):
    """Where a node's program is: ``executable`` in ``lib/<package>/`` of the workspace, or,
    when ``command`` is given, that command line (e.g. a bridge script outside the workspace)."""

    package: str = spec(what='ROS package of the node')
    executable: str = spec(what='executable in lib/<package>/')
    command: tuple = spec((), what='a program and its arguments, e.g. [python3, my_bridge.py]; '
                                   'empty: the executable of the package')


@dataclass(frozen=True)
class LaunchParams(Schema):
    """The ``launch`` section: which executables make the graph.

    ``plant`` may name another node honouring docs/bridge_contract.md (a bridge to real
    vehicles); it gets the same parameters as the simulator.

    Real-time runs (``simulator.mode: realtime``):

    * ``priority``: ``auto`` starts the plant, the allocator and the UAV nodes at a raised CPU
      priority (negative nice values, the plant highest; the recorder lowers its own), as a
      vehicle's computer favours its control loop, when this machine allows it (otherwise a
      warning and normal priority); ``off`` never.
    * ``preflight``: ``auto`` first runs the same graph in lockstep for ``preflight_duration``
      plant seconds and measures the pace this machine holds; a run whose rate needs more than
      that pace divided by ``preflight_margin`` is refused, naming the highest rate it can hold
      (``preflight.py``); ``off`` skips the measurement. A rate is refused only when each of
      ``preflight_tries`` measurements falls short: one run can be slowed by a start-up or a
      passing load on the machine (a client started beside the launcher, say).

    ``start``: ``fork`` (the default) starts the workspace's nodes from one process that has
    imported them all (``cbf_transport_launch/zygote.py``): a launch of the paper's graph then
    spends about half the CPU and starts its plant seconds sooner; ``exec`` starts each node's
    program on its own, as ``ros2 run`` does. A node behind a command prefix (``--hosts``) or with
    a ``command`` of its own is always exec'd.
    """

    plant: NodeSpec = section(NodeSpec, package='cbf_transport_sim', executable='simulator_node')
    allocator: NodeSpec = section(NodeSpec, package='cbf_transport_control', executable='allocator_node')
    uav: NodeSpec = section(NodeSpec, package='cbf_transport_control', executable='uav_node')
    shutdown_timeout: float = spec(10.0, lo=0.0, lo_open=True, what='seconds a node gets to exit after SIGINT')
    priority: str = spec('auto', choices=('auto', 'off'), what=(
        "real time: raise the control loop's CPU priority when the machine allows it"))
    preflight: str = spec('auto', choices=('auto', 'off'), what=(
        'real time: measure first whether this machine holds the rate'))
    preflight_margin: float = spec(1.25, lo=1.0, hi=10.0, what=(
        'lockstep pace needed, as a multiple of the real-time rate'))
    preflight_duration: float = spec(2.0, lo=0.1, hi=60.0, what='plant seconds of the lockstep measurement')
    preflight_tries: int = spec(2, lo=1, hi=5, what=(
        'lockstep measurements before a rate is refused (the best counts)'))
    start: str = spec('fork', choices=('fork', 'exec'), what=(
        "how the workspace's nodes are started: fork = from one process that has imported them all "
        '(a node starts in milliseconds, not a second of CPU); exec = each its own program, as ros2 run does'))
    visualizer: bool = spec(False, what=(
        'start visualizer_node: the 3D scene on /viz/markers, recorded with the run (cbf_launch --viz)'))
    command_layout: str = spec('per_uav', choices=COMMAND_LAYOUTS, what=(
        "the allocator's commands: per_uav = one message per UAV (/uav<i>/allocator_command); team = "
        'every UAV\'s in one message (/team/allocator_command), one publish a step instead of one per UAV'))


def _kills(entries: tuple) -> tuple:
    """``('uav2:8.0', ...)`` -> ``(('uav2', 8.0), ...)``; the node names are checked against the
    team by :meth:`FaultParams.check_nodes`."""
    out = []
    for k in entries:
        node, _, t = str(k).partition(':')
        try:
            tv = float(t)
        except ValueError:
            tv = float('nan')
        if not node or not tv >= 0.0 or tv == float('inf'):
            raise ValueError(f'entry {k!r}: expected "node:time" with a plant time >= 0 s, e.g. uav2:8.0')
        out.append((node, tv))
    return tuple(out)


@dataclass(frozen=True)
class FaultParams(FaultSettings):
    """The ``faults`` section: timeouts of the fault handling (``graph.FaultSettings``) and
    injected faults.

    ``kill`` lists ``node:t`` strings (``uav2:8.0``): the launcher SIGKILLs that node once the
    plant time reaches ``t`` s (the run goes on without it); read as ``((node, t), ...)``.
    ``link_delay`` / ``link_drop`` act on the allocator -> UAV commands and need
    ``simulator.mode: realtime`` (in lockstep a dropped command would only stall the step until
    ``peer_timeout``).
    """

    kill: tuple = spec((), convert=_kills, what=(
        'nodes to SIGKILL at a plant time, e.g. [uav2:8.0]; node one of allocator, simulator, uav<i>'))

    @classmethod
    def from_section(cls, sec: Section, n: int = 3) -> 'FaultParams':
        out = read(cls, sec)
        out.check_nodes(sec, n)
        return out

    def check_nodes(self, sec: Section, n: int) -> None:
        """Every node of ``kill`` is one of a team of ``n`` UAVs."""
        names = {'allocator', 'simulator', 'estimator'} | {f'uav{i}' for i in range(1, n + 1)}
        for node, t in self.kill:
            if node not in names:
                raise sec.error('kill', f'entry {node}:{t:g}: expected "node:time" with node one of '
                                        f'{", ".join(sorted(names))} and a plant time >= 0 s, '
                                        'e.g. uav2:8.0')

    def graph(self) -> dict:
        return self.fault_settings()


def _readers(n: int, objects: dict) -> dict[str, Callable[[Section], Any]]:
    """The reader of every section after ``system``, in reading order (``objects`` holds what
    was read before: the trajectory, last, is checked against the system and controller limits).
    The sections other packages declare (``registry.config_sections``) come before the
    trajectory."""
    from cbf_transport_control.params import ControllerParams
    from cbf_transport_control.trajectories import trajectory_from_section
    from cbf_transport_sim.actuators import ActuatorParams
    from cbf_transport_sim.disturbances import disturbances_from_section
    from cbf_transport_sim.initial import InitialConditions
    from cbf_transport_sim.plant import PlantParams
    from cbf_transport_sim.sensors import SensorParams
    readers = {
        'run': RunParams.from_section,
        'initial': InitialConditions.from_section,
        'disturbances': lambda s: disturbances_from_section(s, n),
        'simulator': PlantParams.from_section,
        'actuators': ActuatorParams.from_section,
        'sensors': SensorParams.from_section,
        'controller': ControllerParams.from_section,
        'launch': LaunchParams.from_section,
        'faults': lambda s: FaultParams.from_section(s, n),
        'outcome': OutcomeParams.from_section,
        'mismatch': ModelMismatch.from_section,
    }
    for name, declared in config_sections().items():
        if name in readers or name in ('system', 'trajectory'):
            raise ConfigError(f'a package declares the config section {name!r}, which the scenario '
                              'file already has: rename the declared section')
        readers[name] = declared.read
    readers['trajectory'] = lambda s: trajectory_from_section(s, objects['system'], objects['controller'])
    return readers


#: The sections each node role gets as ROS parameters (plus those the declared sections name).
CORE_NODE_SECTIONS = {
    'plant': ('system', 'initial', 'disturbances', 'simulator', 'actuators', 'sensors'),
    'estimator': ('controller_system', 'initial'),
    'allocator': ('controller_system', 'trajectory', 'controller'),
    'uav': ('controller_system', 'controller'),
    'visualizer': ('system', 'trajectory', 'controller'),
}


def node_sections(role: str) -> tuple[str, ...]:
    """The sections a node of ``role`` gets: the core ones and every declared section naming it."""
    return CORE_NODE_SECTIONS.get(role, ()) + tuple(
        name for name, sec in config_sections().items() if role in sec.nodes)


@dataclass
class ScenarioConfig:
    """A checked scenario file: the params objects and the ROS parameters of every node."""

    path: str
    data: dict
    objects: dict            # section -> params object
    params: dict             # section -> {section: {key: value}} as ROS parameters
    warnings: list = field(default_factory=list)   # what is allowed but likely not meant (rules.WARNINGS)
    notes: list = field(default_factory=list)      # what the environment changed (CBF_MAX_DURATION)

    @property
    def system(self) -> SystemParams:
        return self.objects['system']

    @property
    def controller_system(self) -> SystemParams:
        """The controllers' model: ``system`` with the ``mismatch`` errors."""
        return self.objects['controller_system']

    @property
    def run(self) -> RunParams:
        return self.objects['run']

    @property
    def launch(self) -> LaunchParams:
        return self.objects['launch']

    def __getitem__(self, section: str):
        return self.objects[section]

    def resolved(self) -> dict:
        """Every section as checked, defaults filled in, in the nodes' parameter form (arrays of
        rows flattened): what the recorder stores in a bag's metadata. ``controller_system`` is
        the controllers' model (``system`` with the ``mismatch`` errors)."""
        return {name: p.get('system' if name == 'controller_system' else name, {})
                for name, p in self.params.items()}

    def graph_params(self, **extra) -> dict:
        plant = self.objects['simulator']
        g = {'duration': float(self.run.duration), 'record': bool(self.run.record),
             'discovery_timeout': float(self.run.discovery_timeout),
             'lockstep': plant.mode == 'lockstep',
             'telemetry_decimation': int(self.run.telemetry_decimation),
             'viz_rate': float(self.run.viz_rate),
             'visualizer': bool(self.objects['launch'].visualizer),
             'command_layout': str(self.objects['launch'].command_layout),
             'estimator': bool(self.objects['sensors'].enabled)}
        g.update(self.objects['faults'].graph())
        g.update(extra)
        sec = Section(g, self.path, 'graph')
        GraphParams.from_section(sec)
        return trace_to_params(sec.trace)

    def node_params(self, role: str, **graph_extra) -> dict:
        """ROS parameters (nested dict) for a node of ``role`` (plant, allocator, uav)."""
        return merge(*(self.params[s] for s in node_sections(role)),
                     self.graph_params(**graph_extra))


def parse_set(assignments: list[str]) -> dict:
    """``['controller.cbf.alpha=4', 'run.duration=5']`` -> nested overrides (values read as in a
    scenario file: ``yamlfile.load_value``)."""
    out: dict = {}
    for a in assignments or []:
        if '=' not in a:
            raise ConfigError(f'--set {a!r}: expected KEY=VALUE, e.g. --set controller.cbf.enabled=false')
        key, raw = a.split('=', 1)
        try:
            value = load_value(raw)
        except ConfigError as exc:
            raise ConfigError(f'--set {a!r}: the value is not valid YAML ({exc})') from None
        set_dotted(out, key.strip(), value)
    return out


def load_yaml(path: str | Path, _chain: tuple = ()) -> dict:
    """The mapping of a scenario file, read by ``yamlfile.load_text`` (YAML 1.2 scalars, no
    duplicate keys). A file may start from another: ``base: paper.yaml`` (a path relative to the
    file's folder) loads that one first and merges this file over it, section into section and
    key into key (``paramfile.merge``), except that a section whose ``type`` differs from the
    base's replaces it whole (a figure-8 trajectory does not inherit the paper sine's keys)."""
    path = Path(path)
    if not path.is_file():
        via = f' (the base of {_chain[-1]})' if _chain else ''
        raise ConfigError(f'{path}{via}: no such config file; pass an existing file, e.g. config/paper.yaml')
    try:
        data = load_text(path.read_text(), str(path))
    except UnicodeDecodeError:
        raise ConfigError(f'{path}: not a text file; a config is a YAML file') from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f'{path}: the top level must be a mapping of sections '
                          f'(run, system, simulator, ...), got {type(data).__name__}')
    if 'base' not in data:
        return data
    base = data.pop('base')
    if not isinstance(base, str) or not base.strip():
        raise ConfigError(f'{path}: base: must name another scenario file (e.g. base: paper.yaml), '
                          f'got {"nothing" if base is None else repr(base)}; or remove the line')
    bpath = (path.parent / base).resolve()
    if bpath in _chain or bpath == path.resolve():
        raise ConfigError(f'{path}: base: {base} makes a cycle ({" -> ".join(str(c) for c in _chain + (path,))}); '
                          'a base must not lead back to this file')
    under = load_yaml(bpath, _chain + (path.resolve(),))
    for name, sec in data.items():
        if isinstance(sec, dict) and isinstance(under.get(name), dict) and \
                'type' in sec and sec['type'] != under[name].get('type'):
            under[name] = {}
    return merge(under, data)


def load_scenario(path: str | Path) -> dict:
    """:func:`load_yaml`, refusing a file that says nothing (empty, only comments, only empty
    sections): every value would be a default, which is no scenario anyone wrote."""
    data = load_yaml(path)
    sections = {'system', *_readers(3, {})}
    if all(k in sections and v in (None, {}, []) for k, v in data.items()):
        raise ConfigError(f'{path}: the file says nothing (it is empty, holds only comments or only '
                          'empty sections); a scenario gives at least the sections it changes '
                          '(run, system, trajectory, controller, ...): start from config/paper.yaml '
                          '(copy it, or write `base: paper.yaml` and the keys that differ)')
    return data


#: The environment variable that shortens every run (:func:`duration_cap`).
MAX_DURATION_ENV = 'CBF_MAX_DURATION'


def duration_cap(data: dict, where: str, env: dict | None = None) -> tuple[dict, str]:
    """``CBF_MAX_DURATION=S`` in the environment: every run lasts at most S plant seconds, but not
    less than its ``run.min_duration``; its metrics window then starts at half the run at the
    latest. The one mechanism that makes every command a short run (the docs' commands in CI, a
    quick try). Returns the contents to read and a note saying what changed ('' if nothing)."""
    raw = (os.environ if env is None else env).get(MAX_DURATION_ENV, '').strip()
    if not raw:
        return data, ''
    try:
        cap = float(raw)
    except ValueError:
        cap = math.nan
    if not cap > 0 or not math.isfinite(cap):
        raise ConfigError(f'{MAX_DURATION_ENV}={raw!r}: expected plant seconds > 0 (e.g. 3), or unset it '
                          'for the runs as configured')
    run = dict(data.get('run') or {})
    duration = float(run.get('duration', RunParams.duration))
    new = min(duration, max(cap, float(run.get('min_duration', 0.0))))
    if new >= duration:
        return data, ''
    run['duration'] = new
    window = float(run.get('window_start', RunParams.window_start))
    run['window_start'] = min(window, 0.5 * new)
    return dict(data, run=run), (f'{MAX_DURATION_ENV}={raw}: {where}: run.duration {duration:g} -> {new:g} s, '
                                 f'metrics from {run["window_start"]:g} s')


def load_config(path: str | Path, overrides: dict | None = None) -> ScenarioConfig:
    """Read and check a scenario file (plus ``overrides``, applied on top of its contents, and the
    environment's ``CBF_MAX_DURATION``: :func:`duration_cap`). An error about an overridden key
    says that its value came from the override, not the file."""
    try:
        return config_from_data(merge(load_scenario(path), overrides or {}), str(path))
    except ConfigError as exc:
        given = [k for k in _dotted_keys(overrides or {}) if f'{path}: {k}:' in str(exc)]
        if not given:
            raise
        raise ConfigError(f'{exc} [{given[0]} was given as an override (--set), not by the file]') from None


def _dotted_keys(tree: dict, prefix: str = '') -> list[str]:
    """The dotted keys of the leaves of a nested dict (``{'a': {'b': 1}}`` -> ``['a.b']``)."""
    out = []
    for key, val in tree.items():
        out += _dotted_keys(val, f'{prefix}{key}.') if isinstance(val, dict) else [f'{prefix}{key}']
    return out


def config_from_data(data: dict, where: str) -> ScenarioConfig:
    """Check the contents ``data`` of the scenario file ``where`` (errors name ``where``), with the
    environment's ``CBF_MAX_DURATION`` applied (:func:`duration_cap`)."""
    data, note = duration_cap(data, where)
    top = Section(data, where, '')
    objects: dict = {}
    params: dict = {}
    sys_sec = top.sub('system')
    objects['system'] = SystemParams.from_section(sys_sec)
    for name, reader in _readers(objects['system'].n, objects).items():
        if name == 'trajectory':    # its path check assumes that the rules across sections hold
            for rule in RULES:
                rule(objects, where)
        objects[name] = reader(top.sub(name))
    for name in objects:   # one trace for the whole file: split it by section
        params[name] = trace_to_params([p for p in top.trace if p.key.startswith(name + '.')])
    top.finish()
    objects['controller_system'] = objects['mismatch'].apply(objects['system'])
    if objects['controller_system'] is objects['system']:
        params['controller_system'] = params['system']
    else:   # the controllers' copy, as the system section they read back
        sec = Section(system_section(objects['controller_system']), where, 'system')
        SystemParams.from_section(sec)
        params['controller_system'] = trace_to_params(sec.trace)
    cfg = ScenarioConfig(where, data, objects, params, notes=[note] if note else [])
    cfg.warnings = [w for w in (warn(objects, where) for warn in WARNINGS) if w]
    note = getattr(objects['trajectory'], 'feasibility_note', None)
    if note:
        cfg.warnings.append(note)
    return cfg
