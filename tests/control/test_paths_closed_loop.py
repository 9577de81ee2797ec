"""The default controller (config/paper.yaml's controller section: robust, min-norm split, each
UAV's CBF) flies the new paths in process, the disturbances of section 5.1 on, with 3 UAVs and
with 4 (attachment points at the 4 top corners of the box)."""

from pathlib import Path

import pytest
import yaml

from cbf_transport_inprocess import closed_loop as rr

CONFIG = Path(__file__).resolve().parents[2] / 'config'
CORNERS = [[0.4, 0.3, 0.2], [-0.4, 0.3, 0.2], [-0.4, -0.3, 0.2], [0.4, -0.3, 0.2]]


def scenario(tmp_path, example: str, n: int, duration: float):
    """paper.yaml with the trajectory of the example file (and 4 UAVs if asked)."""
    data = yaml.safe_load((CONFIG / 'paper.yaml').read_text())
    data['trajectory'] = yaml.safe_load((CONFIG / example).read_text())['trajectory']
    data['run']['duration'] = duration
    if n == 4:
        data['system']['attachment_points'] = CORNERS
    path = tmp_path / f'{n}_{example}'
    path.write_text(yaml.safe_dump(data))
    return rr.load(path)


@pytest.mark.slow
@pytest.mark.parametrize('n', [3, 4])
@pytest.mark.parametrize('example, window', [('figure8.yaml', 5.0), ('waypoints.yaml', 0.0)],
                         ids=['figure8', 'waypoints'])
def test_default_controller_flies_the_path(tmp_path, example, window, n):
    cfg = scenario(tmp_path, example, n, 20.0)
    assert cfg['disturbances'].scale == 1.0 and cfg['controller'].variant == 'robust'
    assert cfg['controller'].split.mode == 'min_norm' and cfg['controller'].cbf.enabled
    res = rr.run(cfg)
    m = res.metrics(window)
    assert not m['diverged'], m['reason']
    assert len(m['min_h_per_cable']) == n
    assert m['min_h'] >= 0.0, m['min_h']                              # every cable in its cone
    assert m['slack_steps'] == 0 and m['min_tension_stage'] > 0.0       # no slack cable
    assert m['min_D'] > 0.0, m['min_D_per_pair']                      # UAVs apart
    assert m['position_rms'] < 0.03, m['position_rms']                # after the start
    assert m['rejected_commands'] == 0
    # the reference moved: this is a path, not a hover
    assert float(abs(res.x_ref - res.x_ref[0]).max()) > 1.0
