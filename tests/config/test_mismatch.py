"""Model mismatch: the controllers' model off the plant's by given fractions (the mismatch section)."""

from pathlib import Path

import numpy as np
import pytest

from cbf_transport_common.mismatch import ModelMismatch
from cbf_transport_common.system import SystemParams
from cbf_transport_common.validation import ConfigError, Section
from cbf_transport_scenario.scenario_file import load_config

PAPER = Path(__file__).resolve().parents[2] / 'config' / 'paper.yaml'
ALL = dict(payload_mass=0.1, payload_inertia=0.2, cable_length=0.05, uav_mass=0.15, attachment_points=0.1)


def test_no_mismatch_is_the_same_object():
    s = SystemParams()
    assert ModelMismatch().apply(s) is s
    assert not ModelMismatch(seed=3).active


def test_sign_mode_puts_every_entry_off_by_exactly_its_fraction():
    s = SystemParams()
    m = ModelMismatch(**ALL, mode='sign', seed=7).apply(s)
    assert abs(m.payload_mass / s.payload_mass - 1.0) == pytest.approx(0.1)
    np.testing.assert_allclose(np.abs(np.diag(m.payload_inertia) / np.diag(s.payload_inertia) - 1.0), 0.2)
    np.testing.assert_allclose(np.abs(m.cable_length / s.cable_length - 1.0), 0.05)
    np.testing.assert_allclose(np.abs(m.uav_mass / s.uav_mass - 1.0), 0.15)
    moved = np.linalg.norm(m.attachment_points - s.attachment_points, axis=1)
    np.testing.assert_allclose(moved, 0.1 * np.linalg.norm(s.attachment_points, axis=1))
    # what is not a modelling error stays
    assert m.gravity == s.gravity and m.cone_half_angle == s.cone_half_angle
    np.testing.assert_array_equal(m.payload_size, s.payload_size)
    # random directions: over a few seeds both signs occur
    signs = {np.sign(ModelMismatch(payload_mass=0.1, seed=k).apply(s).payload_mass - 1.8) for k in range(8)}
    assert signs == {-1.0, 1.0}


def test_uniform_mode_stays_within_the_fractions_and_shares_the_signs():
    s = SystemParams()
    for seed in range(5):
        u = ModelMismatch(**ALL, mode='uniform', seed=seed).apply(s)
        g = ModelMismatch(**ALL, mode='sign', seed=seed).apply(s)
        assert abs(u.payload_mass / s.payload_mass - 1.0) <= 0.1
        assert np.all(np.abs(u.uav_mass / s.uav_mass - 1.0) <= 0.15)
        assert np.all(np.linalg.norm(u.attachment_points - s.attachment_points, axis=1)
                      <= 0.1 * np.linalg.norm(s.attachment_points, axis=1) + 1e-15)
        assert np.all(np.sign(u.cable_length - 1.0) == np.sign(g.cable_length - 1.0))
        assert np.min(np.linalg.eigvalsh(u.payload_inertia)) > 0


def test_scale_multiplies_every_fraction():
    s = SystemParams()
    a = ModelMismatch(**ALL, seed=3, scale=2.0).apply(s)
    b = ModelMismatch(**{k: 2.0 * v for k, v in ALL.items()}, seed=3).apply(s)
    for f in ('payload_mass', 'payload_inertia', 'uav_mass', 'cable_length', 'attachment_points'):
        np.testing.assert_allclose(getattr(a, f), getattr(b, f), rtol=1e-15)
    assert not ModelMismatch(**ALL, scale=0.0).active
    assert ModelMismatch(**ALL, scale=0.0).apply(s) is s


def test_one_fraction_does_not_move_the_others():
    s = SystemParams()
    a = ModelMismatch(payload_mass=0.1, seed=4).apply(s)
    b = ModelMismatch(payload_mass=0.1, cable_length=0.2, seed=4).apply(s)
    assert a.payload_mass == b.payload_mass
    np.testing.assert_array_equal(a.cable_length, s.cable_length)
    assert not np.array_equal(b.cable_length, s.cable_length)


def test_full_inertia_stays_symmetric_positive_definite():
    J = np.array([[0.08, 0.01, 0.0], [0.01, 0.12, 0.02], [0.0, 0.02, 0.15]])
    s = SystemParams(payload_inertia=J)
    m = ModelMismatch(payload_inertia=0.5, mode='uniform', seed=1).apply(s)
    np.testing.assert_allclose(m.payload_inertia, m.payload_inertia.T)
    assert np.min(np.linalg.eigvalsh(m.payload_inertia)) > 0


def test_plant_keeps_the_true_system_and_the_controllers_get_the_perturbed_one():
    cfg = load_config(PAPER, {'mismatch': {**ALL, 'seed': 2}})
    true, model = cfg.system, cfg.controller_system
    assert true.payload_mass == 1.8 and model.payload_mass != 1.8
    # the graph: the simulator's parameters are the truth, the controllers' the model
    assert cfg.node_params('plant')['system']['payload_mass'] == 1.8
    for role in ('allocator', 'uav'):
        p = cfg.node_params(role)['system']
        assert p['payload_mass'] == model.payload_mass
        np.testing.assert_array_equal(p['attachment_points'], model.attachment_points.ravel())
        np.testing.assert_array_equal(p['cable_length'], model.cable_length)
        # what a node reads back from those parameters is the model
        back = SystemParams.from_section(Section(_unflatten(p), 'node', 'system'))
        np.testing.assert_allclose(back.payload_inertia, model.payload_inertia)
        np.testing.assert_allclose(back.attachment_points, model.attachment_points)
    plain = load_config(PAPER)
    assert plain.controller_system is plain.system
    assert plain.node_params('uav')['system'] == plain.node_params('plant')['system']


def _unflatten(p: dict) -> dict:
    out = dict(p)
    out['attachment_points'] = np.reshape(p['attachment_points'], (-1, 3)).tolist()
    return out


def test_the_in_process_run_gives_the_controllers_the_model():
    from cbf_transport_inprocess import closed_loop as rr
    base = rr.run(load_config(PAPER), duration=0.2)
    off = rr.run(load_config(PAPER, {'mismatch': {'payload_mass': 0.3, 'seed': 0}}), duration=0.2)
    # the plant starts the same; the heavier or lighter model asks for other cable forces at once
    np.testing.assert_array_equal(base.x[0], off.x[0])
    assert not np.allclose(base.mu_d[0], off.mu_d[0])


@pytest.mark.parametrize('data, words', [
    ({'payload_mass': -0.1}, ['mismatch.payload_mass', '>= 0.0']),
    ({'cable_length': 0.95}, ['mismatch.cable_length', '<= 0.9']),
    ({'uav_mass': 'ten'}, ['mismatch.uav_mass', 'must be a number']),
    ({'mode': 'gauss'}, ['mismatch.mode', 'sign, uniform']),
    ({'seed': -2}, ['mismatch.seed', '>= 0']),
    ({'payload_mas': 0.1}, ['mismatch', 'unknown key(s) payload_mas']),
    ({'uav_mass': 0.5, 'scale': 2.0}, ['mismatch.scale', 'uav_mass x scale', 'exceeds 0.9']),
    ({'scale': -1.0}, ['mismatch.scale', '>= 0']),
])
def test_bad_mismatch_values_are_named(data, words):
    with pytest.raises(ConfigError) as e:
        load_config(PAPER, {'mismatch': data})
    for w in words:
        assert w in str(e.value)
