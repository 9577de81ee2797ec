"""The path figures command: one type, in process, writes its PNG and the metrics."""

import json

import pytest

from cbf_transport_jobs import path_figures


@pytest.mark.slow
def test_path_figures_writes_the_png_and_metrics(tmp_path):
    from figcheck import lines_of, saved_figures
    out = tmp_path / 'figs'
    with saved_figures() as figs:
        assert path_figures.main(['--only', 'waypoints', '--out', str(out), '--json', str(tmp_path / 'm.json')]) == 0
    assert (out / 'paths_waypoints.png').is_file()
    fig = figs['paths_waypoints.png']
    top = [ln.get_label() for ln in lines_of(fig, 'y [m]')]        # the top view: reference, flown, waypoints
    assert {'reference', 'flown (payload)', 'waypoints'} <= set(top), top
    assert lines_of(fig, 'z [m]') and lines_of(fig, 'yaw [deg]') and lines_of(fig, '|x_L - x_L^d| [cm]')
    rows = json.loads((tmp_path / 'm.json').read_text())
    assert [r['type'] for r in rows] == ['waypoints']
    r = rows[0]
    assert not r['diverged'] and r['min_h'] >= 0.0
    assert r['usage']['horizontal acceleration']['value'] < r['usage']['horizontal acceleration']['limit']


@pytest.mark.slow
def test_live_figure_flies_the_switch_and_keeps_the_cones(tmp_path):
    """The README's live switch, in process: the figure eight is accepted and flown after a
    continuous switch (cones held, RMS < 3 cm), the too-fast path is rejected with the reason."""
    from figcheck import saved_figures

    from cbf_transport_jobs import live_figure
    out = tmp_path / 'figs'
    with saved_figures() as figs:
        assert live_figure.main(['--out', str(out), '--json', str(tmp_path / 'live.json')]) == 0
    fig = figs['paths_live.png']
    labels = [ln.get_label() for ax in fig.axes for ln in ax.get_lines()]
    assert any('reference' in x for x in labels) and any('flown' in x for x in labels), labels
    doc = json.loads((tmp_path / 'live.json').read_text())
    ok, no = doc['answers']
    assert ok['accepted'] and ok['switch_ns'] == round(live_figure.LIVE[0][2] * 1e9) and ok['transition'] > 0
    assert not no['accepted'] and 'too aggressive' in no['reason']
    m = doc['metrics']
    assert m['min_h'] >= 0.0 and m['slack_steps'] == 0 and m['position_rms'] < 0.03
