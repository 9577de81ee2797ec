"""Controller parameters: presets per variant, explicit keys override, unknown keys rejected."""

import pytest

from cbf_transport_common.validation import ConfigError, Section
from cbf_transport_control.params import PRESETS, ControllerParams


def read(d):
    return ControllerParams.from_section(Section(d, 'c.yaml', 'controller'))


#: What each variant is (the README's Variants table), written here independently of ``PRESETS``.
PRINTED = {'cbf.barrier': 'hocbf', 'cbf.bound': 'paper', 'cbf.relaxation': False, 'thrust_limits.enabled': False,
           'estimators.hold_on_constraint': False, 'estimators.clamp': False, 'payload_limits.enabled': False}
ROBUST = {'cbf.barrier': 'tilt', 'cbf.bound': 'tight', 'cbf.relaxation': True, 'thrust_limits.enabled': True,
          'estimators.hold_on_constraint': True, 'estimators.clamp': True, 'payload_limits.enabled': True}


@pytest.mark.parametrize('variant, expected', [('printed', PRINTED), ('robust', ROBUST)])
def test_each_variant_is_what_the_readme_says(variant, expected):
    p = read({'variant': variant})
    assert p.variant == variant
    got = {k: getattr(getattr(p, k.split('.')[0]), k.split('.')[1]) for k in expected}
    assert got == expected
    # every switch the presets set is one the README's table lists, and the reverse
    assert {f'{sub}.{key}' for sub, key in PRESETS[variant]} == set(expected)
    assert read({}).variant == 'robust'


def test_explicit_keys_override_the_preset():
    p = read({'variant': 'printed', 'cbf': {'bound': 'tight', 'relaxation': True}, 'split': {'mode': 'constrained'}})
    assert p.cbf.bound == 'tight' and p.cbf.relaxation and p.split.mode == 'constrained'
    assert p.cbf.barrier == 'hocbf' and not p.thrust_limits.enabled      # the rest stays printed
    q = read({'variant': 'robust', 'estimators': {'hold_on_constraint': False}})
    assert not q.estimators.hold_on_constraint and q.estimators.clamp


def test_gains_are_the_same_in_both_variants():
    a, b = read({'variant': 'printed'}), read({'variant': 'robust'})
    assert a.payload == b.payload and a.cable == b.cable
    for f in ('gamma_xL', 'gamma_RL', 'gamma_xi', 'c_x', 'c_R', 'c_q'):
        assert getattr(a.estimators, f) == getattr(b.estimators, f)
    assert (a.cbf.alpha, a.cbf.beta, a.cbf.delta) == (b.cbf.alpha, b.cbf.beta, b.cbf.delta)


@pytest.mark.parametrize('data,needle', [
    ({'variant': 'fancy'}, 'controller.variant'),
    ({'cbf': {'alpah': 3}}, 'controller.cbf: unknown key(s) alpah'),
    ({'gains': {}}, 'controller: unknown key(s) gains'),
    ({'payload_gains': {'k_x': 0}}, 'controller.payload_gains.k_x: must be > 0'),
    ({'thrust_limits': {'z_min': 10, 'z_max': 5}}, 'controller.thrust_limits.z_max: must be > z_min'),
    ({'split': {'facets': 2}}, 'controller.split.facets'),
    ({'cbf': {'barrier': 'sphere'}}, 'controller.cbf.barrier'),
    ({'qp': {'eps_abs': 0.1}}, 'controller.qp.eps_abs'),
])
def test_bad_values_name_file_and_key(data, needle):
    with pytest.raises(ConfigError) as e:
        read(data)
    assert 'c.yaml' in str(e.value) and needle in str(e.value), str(e.value)


def test_round_trip_and_code_overrides():
    p = read({'variant': 'printed', 'cbf': {'enabled': False}})
    assert read(p.to_dict()) == p
    q = ControllerParams.preset('robust').with_switches(**{'cbf.enabled': False, 'split.tension_min': 3.0})
    assert not q.cbf.enabled and q.split.tension_min == 3.0 and q.variant == 'robust'
