"""Closed loop on the plant, in process (the reference run), the disturbances of section 5.1 on."""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from cbf_transport_inprocess import closed_loop as rr

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'paper.yaml'


def run(duration, **ov):
    sets = ov.pop('sets', {})
    cfg = rr.load(CONFIG, rr.overrides_for(duration=duration, sets=sets, **ov))
    return cfg, rr.run(cfg)


@pytest.mark.slow
def test_hover_settles_on_the_desired_directions_and_tensions(tmp_path):
    data = yaml.safe_load(CONFIG.read_text())
    data['trajectory'] = {'type': 'hover', 'position': [0.0, 0.0, 0.0], 'yaw': 0.0}
    data['disturbances'] = {'enabled': False}
    path = tmp_path / 'hover.yaml'
    path.write_text(yaml.safe_dump(data))
    res = rr.run(rr.load(path, rr.overrides_for(variant='robust', duration=8.0)))
    assert not res.diverged
    last = -1
    qd = res.mu_d[last] / np.linalg.norm(res.mu_d[last], axis=1)[:, None]
    ang = np.arccos(np.clip(np.einsum('ij,ij->i', qd, res.q[last]), -1, 1))
    assert np.all(ang < 1e-4), ang                                            # q_i = q_i^d
    np.testing.assert_allclose(res.tension[last], np.linalg.norm(res.mu_d[last], axis=1), rtol=1e-4)
    assert res.position_error[last] < 1e-4
    np.testing.assert_allclose(res.tension[last].sum(), 1.8 * 9.81, rtol=1e-4)    # they carry the payload


@pytest.mark.slow
def test_printed_divergence_is_detected_and_reported():
    """The printed method with the CBF on the paper start diverges (docs/paper/findings.md): the run stops
    cleanly with the reason instead of crashing, and the arrays end at the last step."""
    cfg, res = run(4.0, variant='printed', cbf=True, start='paper')
    m = res.metrics(5.0)
    assert res.diverged and m['diverged'] and res.reason
    assert len(res.t) < 800 and res.t.shape[0] == res.q.shape[0] == res.thrust.shape[0]
    assert np.all(np.isfinite(res.thrust))
    assert math.isnan(m['position_rms'])


def test_reference_cli_writes_metrics(tmp_path, capsys):
    out = tmp_path / 'm.json'
    assert rr.main(['--config', str(CONFIG), '--no-cbf', '--start', 'smooth', '--duration', '0.5',
                    '--json', str(out)]) == 0
    import json
    m = json.loads(out.read_text())
    assert m['cbf'] is False and m['start'] == 'smooth' and m['steps'] == 100 and not m['diverged']
    assert set(m['min_D_per_pair']) == {'1-2', '1-3', '2-3'}
    table = capsys.readouterr().out
    assert '| robust | off | smooth | ran 0.5 s |' in table
    assert rr.main(['--config', str(tmp_path / 'missing.yaml')]) == 2
