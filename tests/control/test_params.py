"""Controller parameters: presets per variant, explicit keys override, unknown keys rejected."""

import pytest

from cbf_transport_common.validation import ConfigError, Section
from cbf_transport_control.params import PRESETS, ControllerParams


def read(d):
    return ControllerParams.from_section(Section(d, 'c.yaml', 'controller'))


def test_variants_select_every_switch():
    for variant, switches in PRESETS.items():
        p = read({'variant': variant})
        assert p.variant == variant
        for (sub, key), value in switches.items():
            assert getattr(getattr(p, sub), key) == value, (variant, sub, key)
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
