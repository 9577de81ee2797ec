"""The generic reader of ``schema.py``: every field read by its annotation with the Section
getters (so the trace that declares the ROS parameters is the schema), defaults and presets,
conditional keys, sub-sections, cross-field checks, and the same checks for objects built in
code."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from cbf_transport_common.schema import Schema, read, section, spec, validate
from cbf_transport_common.validation import ConfigError, Section


@dataclass(frozen=True)
class Inner(Schema):
    gain: float = spec(2.0, lo=0.0, lo_open=True, what='a gain in 1/s')
    on: bool = spec(False, what='a switch')


@dataclass(frozen=True)
class Flat(Schema):
    seed: int = spec(0, lo=0, what='a seed')


@dataclass(frozen=True)
class Toy(Schema):
    mode: str = spec('a', choices=('a', 'b'), presets={'a': {}, 'b': {('inner', 'on'): True, 'rate': 9.0}},
                     what='the mode')
    rate: float = spec(1.0, lo=0.0, hi=10.0, what='a rate in Hz')
    count: int = spec(3, lo=1, hi=5, what='a count')
    points: np.ndarray = spec([[0.0, 0.0, 1.0]], shape=(None, 3), what='points in m')
    mass: np.ndarray = spec(1.0, per='points', lo=0.0, lo_open=True, what='one mass per point',
                            factory=lambda: np.ones(1))
    pair: tuple = spec((1.0, 2.0), shape=(2,), what='two numbers')
    words: tuple = spec((), what='a command line')
    extra: float = spec(0.5, when={'mode': 'b'}, what='only in mode b')
    inner: Inner = section(Inner, key='inner_keys')
    flat: Flat = section(Flat, inline=True)
    doubled: float = spec(1.0, convert=lambda v: 2.0 * v, what='doubled on reading')

    def check(self, sec: Section) -> None:
        if self.count > len(self.points) + 2:
            raise sec.error('count', f'at most {len(self.points) + 2} with these points, got {self.count}')


def rd(data, **defaults):
    sec = Section(data, 'toy.yaml', 'toy')
    return read(Toy, sec, **defaults), sec


def test_defaults_and_the_trace_are_the_schema():
    t, sec = rd({})
    assert (t.mode, t.rate, t.count, t.pair, t.words, t.extra, t.doubled) == ('a', 1.0, 3, (1.0, 2.0), (), 0.5, 2.0)
    assert t.inner == Inner() and t.flat == Flat()
    np.testing.assert_array_equal(t.mass, [1.0])
    trace = {p.key: p for p in sec.trace}
    assert set(trace) == {'toy.mode', 'toy.rate', 'toy.count', 'toy.points', 'toy.mass', 'toy.pair', 'toy.words',
                          'toy.inner_keys.gain', 'toy.inner_keys.on', 'toy.seed', 'toy.doubled'}
    r = trace['toy.rate']
    assert (r.kind, r.lo, r.hi, r.what) == ('float', 0.0, 10.0, 'a rate in Hz')
    assert trace['toy.mode'].choices == ('a', 'b') and trace['toy.words'].kind == 'strings'
    assert trace['toy.points'].shape == (1, 3) and trace['toy.count'].kind == 'int'


def test_values_per_row_presets_and_conditional_keys():
    t, _ = rd({'points': [[0, 0, 1], [1, 0, 1]], 'mass': 2.0, 'words': ['python3', 'x.py']})
    np.testing.assert_array_equal(t.mass, [2.0, 2.0])
    assert t.words == ('python3', 'x.py')
    b, sec = rd({'mode': 'b', 'extra': 0.25})
    assert b.inner.on and b.rate == 9.0 and b.extra == 0.25          # the preset of mode b
    assert 'toy.extra' in {p.key for p in sec.trace}
    assert rd({'mode': 'b', 'rate': 2.0, 'inner_keys': {'on': False}})[0].rate == 2.0   # explicit keys win
    assert rd({}, rate=4.0, inner={'gain': 3.0})[0].inner.gain == 3.0                  # caller defaults
    with pytest.raises(ConfigError, match=r'toy.yaml: toy: unknown key\(s\) extra'):
        rd({'extra': 1.0})                                              # only with mode b


@pytest.mark.parametrize('data, words', [
    ({'rate': 11}, ['toy.yaml: toy.rate: must be <= 10.0, got 11.0 (a rate in Hz)']),
    ({'count': 2.5}, ['toy.count: must be an integer']),
    ({'mode': 'c'}, ['toy.mode: must be one of a, b']),
    ({'mass': [1.0, 2.0]}, ['toy.mass: must have one entry per UAV (1)']),
    ({'pair': [1.0]}, ['toy.pair: must have shape 2']),
    ({'words': 'python3'}, ['toy.words: must be a list of strings']),
    ({'inner_keys': {'gain': 0}}, ['toy.inner_keys.gain: must be > 0.0']),
    ({'inner_keys': {'gian': 1}}, ['toy.inner_keys: unknown key(s) gian']),
    ({'seed': -1}, ['toy.seed: must be >= 0']),
    ({'count': 4}, ['toy.count: at most 3 with these points, got 4']),
])
def test_errors_name_file_key_value_and_fix(data, words):
    with pytest.raises(ConfigError) as e:
        rd(data)
    for w in words:
        assert w in str(e.value), str(e.value)


def test_objects_built_in_code_get_the_same_checks():
    from cbf_transport_sim.plant import PlantParams
    assert PlantParams(control_rate=100, substeps=2).control_period_ns == 10_000_000
    with pytest.raises(ValueError, match=r'in code: PlantParams.substeps: must be >= 1'):
        PlantParams(substeps=0)
    with pytest.raises(ValueError, match=r'in code: PlantParams.control_rate: .*whole number of nanoseconds'):
        PlantParams(control_rate=300.0)

    @dataclass(frozen=True)
    class Checked(Schema):
        x: float = spec(1.0, lo=0.0)

        def __post_init__(self):
            validate(self)

    with pytest.raises(ConfigError, match='Checked.x: must be >= 0.0, got -1.0'):
        Checked(x=-1.0)
    sec = Section({'x': -2.0}, 'f.yaml', 'c')
    with pytest.raises(ConfigError, match='f.yaml: c.x: must be >= 0.0'):   # a file's error names the file
        Checked.from_section(sec)


def test_every_section_reader_is_a_schema():
    """The sections of a scenario are read by schema dataclasses (no hand-written bodies)."""
    from cbf_transport_common.graph import GraphParams
    from cbf_transport_common.mismatch import ModelMismatch
    from cbf_transport_common.system import SystemParams
    from cbf_transport_control import trajectories as tr
    from cbf_transport_control.params import ControllerParams
    from cbf_transport_mujoco.model import MujocoParams
    from cbf_transport_scenario.scenario_file import FaultParams, LaunchParams, NodeSpec, RunParams
    from cbf_transport_sim.disturbances import DisturbanceSettings
    from cbf_transport_sim.initial import InitialConditions
    from cbf_transport_sim.plant import PlantParams
    from cbf_transport_viz.live_scene import VisualizerParams
    for cls in (RunParams, NodeSpec, LaunchParams, FaultParams, VisualizerParams, GraphParams, ModelMismatch,
                SystemParams, ControllerParams, MujocoParams, DisturbanceSettings, InitialConditions, PlantParams,
                *tr._TYPES.values()):
        assert issubclass(cls, Schema), cls
        assert cls.from_section.__func__ is Schema.from_section.__func__ or cls is FaultParams, cls
