"""The path figures command: one type, in process, writes its PNG and the metrics."""

import json

import pytest

from cbf_transport_jobs import path_figures


@pytest.mark.slow
def test_path_figures_writes_the_png_and_metrics(tmp_path):
    out = tmp_path / 'figs'
    assert path_figures.main(['--only', 'waypoints', '--out', str(out), '--json', str(tmp_path / 'm.json')]) == 0
    png = out / 'paths_waypoints.png'
    assert png.is_file() and png.read_bytes()[:4] == b'\x89PNG'
    rows = json.loads((tmp_path / 'm.json').read_text())
    assert [r['type'] for r in rows] == ['waypoints']
    r = rows[0]
    assert not r['diverged'] and r['min_h'] >= 0.0
    assert r['usage']['horizontal acceleration']['value'] < r['usage']['horizontal acceleration']['limit']


@pytest.mark.slow
def test_live_figure_flies_the_switch_and_keeps_the_cones(tmp_path):
    """The README's live switch, in process: the figure eight is accepted and flown after a
    continuous switch (cones held, RMS < 3 cm), the too-fast path is rejected with the reason."""
    from cbf_transport_jobs import live_figure
    out = tmp_path / 'figs'
    assert live_figure.main(['--out', str(out), '--json', str(tmp_path / 'live.json')]) == 0
    assert (out / 'paths_live.png').read_bytes()[:4] == b'\x89PNG'
    doc = json.loads((tmp_path / 'live.json').read_text())
    ok, no = doc['answers']
    assert ok['accepted'] and ok['switch_ns'] == round(live_figure.LIVE[0][2] * 1e9) and ok['transition'] > 0
    assert not no['accepted'] and 'too aggressive' in no['reason']
    m = doc['metrics']
    assert m['min_h'] >= 0.0 and m['slack_steps'] == 0 and m['position_rms'] < 0.03
