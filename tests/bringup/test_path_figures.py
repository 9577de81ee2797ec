"""The path figures command: one type, in process, writes its PNG and the metrics."""

import json

import pytest

from cbf_transport_bringup import path_figures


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
