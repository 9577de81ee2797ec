"""Analysis: a bag becomes a Flight with the known answers of a synthetic run; its metrics,
figures and the CLI's errors."""

from __future__ import annotations

import json
import math

import bagsynth as S
import numpy as np
import pytest

from cbf_transport_analysis import analyze as analysis
from cbf_transport_analysis.metrics import flight_metrics
from cbf_transport_analysis.run_arrays import flight_from_bag
from cbf_transport_common import topics as T
from cbf_transport_recording import bag


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('runs')
    S.write_synthetic_run(root / 'cbf', cbf=True)
    S.write_synthetic_run(root / 'nocbf', cbf=False, storage='sqlite3')
    return root / 'cbf', root / 'nocbf'


@pytest.fixture(scope='module')
def flight(bags):
    return flight_from_bag(bags[0])


def test_the_flight_has_the_known_answers(flight):
    f = flight
    assert f.steps == S.STEPS and f.n == 3 and f.pairs == [(1, 2), (1, 3), (2, 3)]
    k = np.arange(S.STEPS)
    np.testing.assert_allclose(f.D[:, 2], [S.d23(i) for i in k], atol=1e-12)
    np.testing.assert_allclose(f.D[:, 0], [S.d12(i) for i in k], atol=1e-12)
    np.testing.assert_allclose(f.h.min(axis=0), [S.H[1], S.H2_MIN, S.H[3]], atol=1e-12)
    assert f.thrust[0, 0, 2] == 25.0 and f.mu_d[5, 1, 2] == 15.0
    assert f.cbf is True and np.sum(np.any(f.cbf_active, axis=1)) == 70


def test_metrics_have_the_known_answers(flight):
    m = flight_metrics(flight, window_start=S.WINDOW)
    assert m['steps'] == S.STEPS and m['covered_time'] == pytest.approx(S.STEPS * S.DT)
    assert m['error_samples'] == S.STEPS // 2
    assert m['position_rms'] == pytest.approx(S.POS_ERR, abs=1e-12)
    assert m['position_max'] == pytest.approx(S.POS_ERR, abs=1e-12)
    assert m['attitude_rms_deg'] == pytest.approx(math.degrees(S.YAW_ERR), abs=1e-5)
    assert m['min_D_per_pair']['2-3'] == pytest.approx(S.D23_MIN, abs=1e-12)
    assert m['min_D_per_pair']['1-2'] == pytest.approx(S.d12(S.STEPS // 2), abs=1e-12)
    assert m['min_D'] == pytest.approx(S.D23_MIN, abs=1e-12)
    k = np.arange(S.STEPS)
    assert m['collision_steps'] == int(np.sum([S.d23(i) < 0 for i in k]))
    assert m['min_h_per_cable'] == pytest.approx([S.H[1], S.H2_MIN, S.H[3]])
    assert m['min_h'] == pytest.approx(S.H2_MIN)
    assert m['cbf_active_steps'] == 70 and m['slack_steps'] == 3
    assert m['min_tension'] == pytest.approx(S.MIN_TENSION)
    assert m['qp_solves'] == 3 * S.STEPS * 9 // 10          # the skipped steps are not solves
    assert m['qp_time_median_us'] == pytest.approx(50.0)
    assert m['qp_time_p99_us'] == pytest.approx(900.0)
    assert m['max_thrust'] == pytest.approx(25.0)


def test_the_window_start_is_honoured(flight):
    m = flight_metrics(flight, window_start=0.0)
    n = S.STEPS // 2
    assert m['position_rms'] == pytest.approx(math.sqrt((n * 0.5 ** 2 + n * S.POS_ERR ** 2) / S.STEPS), abs=1e-12)
    assert m['position_max'] == pytest.approx(0.5)
    m = flight_metrics(flight, window_start=1e6)
    assert math.isnan(m['position_rms']) and m['error_samples'] == 0


def test_without_safety_status_the_cbf_flag_comes_from_the_team_state(tmp_path):
    S.write_synthetic_run(tmp_path / 'b', safety=False)
    f = flight_from_bag(tmp_path / 'b')
    m = flight_metrics(f)
    # the plant echoes a command's flag in the next state: the last step's flag is not seen
    assert m['cbf_active_steps'] == 70 and m['qp_solves'] == 0
    assert np.all(f.qp_status == -1)


def test_cli_two_bags_side_by_side(bags, tmp_path, capsys):
    out = tmp_path / 'out'
    from figcheck import has_series, saved_figures
    with saved_figures() as figs:
        assert analysis.main([str(bags[0]), str(bags[1]), '--out', str(out)]) == 0
    printed = capsys.readouterr().out
    doc = json.loads((out / 'metrics.json').read_text())
    assert [r['label'] for r in doc['runs']] == ['with CBF', 'without CBF']
    without = doc['runs'][1]
    assert without['cbf'] is False and without['cbf_active_steps'] == 0
    assert without['qp_solves'] == 0
    assert without['position_rms'] == pytest.approx(S.POS_ERR, abs=1e-12)
    assert doc['runs'][0]['clean_close'] is True and doc['runs'][0]['bag_problems'] == []
    counts = doc['runs'][0]['message_counts']
    assert {counts.pop(t) for t in T.reference_topics()} == {0}       # no live path was sent
    assert set(counts.values()) == {S.STEPS}
    names = {'position.png', 'attitude.png', 'tracking_error.png', 'separation_23.png',
             'separations.png', 'barrier.png', 'cable_angles.png', 'tensions.png'}
    assert {p.name for p in out.glob('*.png')} == names
    assert set(figs) == names
    # what the figures show is the runs' own data: h_i of each cable against t, D_23, the cone line
    from cbf_transport_analysis.run_arrays import flight_from_bag
    f = flight_from_bag(bags[0])
    for i in range(f.n):
        assert has_series(figs['barrier.png'], 'h', f.t, f.h[:, i]), i
    assert has_series(figs['separation_23.png'], 'D_{23}', f.t, f.D[:, f.pairs.index((2, 3))])
    titles = [ax.get_title() for ax in figs['barrier.png'].axes]
    assert 'with CBF' in titles and 'without CBF' in titles
    for text in ('| label | outcome | min h |', 'with CBF', 'without CBF', str(out / 'metrics.json')):
        assert text in printed
    assert analysis.main([str(bags[0]), str(bags[1]), '--out', str(out), '--no-figures',
                          '--labels', 'A', 'B']) == 0
    assert [r['label'] for r in json.loads((out / 'metrics.json').read_text())['runs']] == ['A', 'B']
    assert analysis.main([str(bags[0]), '--out', str(out), '--labels', 'A', 'B']) == 1


def test_cli_rejects_missing_and_corrupt_bags(tmp_path, capsys):
    missing = tmp_path / 'missing'
    assert analysis.main([str(missing), '--no-figures']) == 1
    err = capsys.readouterr().err
    assert str(missing) in err and 'does not exist' in err
    broken = tmp_path / 'broken'
    S.write_synthetic_run(broken, steps=5)
    f, = broken.glob('*.mcap')          # the bag's one storage file
    f.write_bytes(b'\x89MCAP0\r\n' + b'\0' * 64)
    assert analysis.main([str(broken), '--no-figures']) == 1
    err = capsys.readouterr().err
    assert str(broken) in err and 'repair' in err
    with pytest.raises(SystemExit):
        analysis.main([str(broken), '--window-start', '-1'])


def test_a_bag_that_is_not_a_run_is_explained(tmp_path):
    path = tmp_path / 'other'
    with bag.BagWriter(path) as w:
        w.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    with pytest.raises(bag.BagError, match='no /team/state'):
        analysis.analyze([path], tmp_path / 'o', figures=False)
    S.write_synthetic_run(tmp_path / 'noscenario', steps=5, scenario=False)
    with pytest.raises(bag.BagError, match='--config'):
        analysis.analyze([tmp_path / 'noscenario'], tmp_path / 'o', figures=False)
