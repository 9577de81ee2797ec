"""Analysis: metrics with known answers on synthetic bags, figures, CLI errors."""

from __future__ import annotations

import json
import math

import bagsynth as S
import numpy as np
import pytest

from cbf_transport_bringup import analysis, bag
from cbf_transport_common import geometry


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('runs')
    S.write_synthetic_run(root / 'cbf', cbf=True)
    S.write_synthetic_run(root / 'nocbf', cbf=False, storage='sqlite3')
    return root / 'cbf', root / 'nocbf'


@pytest.fixture(scope='module')
def series(bags):
    return analysis.RunSeries(bag.load_run(bags[0]))


def test_metrics_have_the_known_answers(series):
    m = analysis.compute_metrics(series, window_start=S.WINDOW)
    assert m['cbf'] is True and m['label'].startswith('with CBF')
    assert m['steps'] == S.STEPS and m['duration_s'] == pytest.approx((S.STEPS - 1) * S.DT)
    assert m['error_samples'] == S.STEPS // 2
    assert m['position_error_rms_m'] == pytest.approx(S.POS_ERR, abs=1e-12)
    assert m['position_error_max_m'] == pytest.approx(S.POS_ERR, abs=1e-12)
    assert m['position_error_rms_xyz_m'] == pytest.approx([S.POS_ERR, 0, 0], abs=1e-12)
    assert m['attitude_error_rms_rad'] == pytest.approx(S.YAW_ERR, abs=1e-7)
    assert m['attitude_error_max_deg'] == pytest.approx(math.degrees(S.YAW_ERR), abs=1e-5)
    assert m['min_separation_m']['2-3'] == pytest.approx(S.D23_MIN, abs=1e-12)
    assert m['min_separation_m']['1-2'] == pytest.approx(0.92)
    assert m['min_separation_m']['1-3'] == pytest.approx(0.93)
    assert m['min_separation_overall_m'] == pytest.approx(S.D23_MIN, abs=1e-12)
    k = np.arange(S.STEPS)
    assert m['collision_steps'] == int(np.sum(0.3 + 0.4 * np.cos(2 * np.pi * k / S.STEPS) < 0))
    assert m['min_barrier'] == pytest.approx({'1': 0.05, '2': S.H2_MIN, '3': 0.01})
    assert m['min_barrier_overall'] == pytest.approx(S.H2_MIN)
    assert m['cbf_active_steps'] == 70
    assert m['cbf_active_steps_per_uav'] == {'1': 0, '2': 50, '3': 50}
    assert m['slack_steps'] == 3
    assert m['min_tension_N'] == pytest.approx(S.MIN_TENSION)
    assert m['min_tension_per_cable_N'] == pytest.approx({'1': S.MIN_TENSION, '2': 0.0, '3': 5.0})
    assert m['filter_steps'] == 3 * S.STEPS
    assert m['qp_solves'] == 3 * S.STEPS * 9 // 10          # the skipped steps are not solves
    assert m['qp_solve_time_median_s'] == pytest.approx(5e-5)
    assert m['qp_solve_time_p99_s'] == pytest.approx(9e-4)
    assert m['qp_solve_time_max_s'] == pytest.approx(9e-4)
    assert m['filter_time_median_s'] == pytest.approx(5e-5)
    assert m['corrected_steps_cbf_disabled'] == 0
    assert m['qp_status_counts'] == {'QP_SOLVED': 3 * S.STEPS}
    assert m['split_solve_time_median_s'] == pytest.approx(2e-5)
    assert set(m['message_counts'].values()) == {S.STEPS} and len(m['message_counts']) == 17
    assert m['clean_close'] is True and m['bag_problems'] == []


def test_the_window_start_is_honoured(series):
    m = analysis.compute_metrics(series, window_start=0.0)
    n = S.STEPS // 2
    assert m['position_error_rms_m'] == pytest.approx(
        math.sqrt((n * 0.5 ** 2 + n * S.POS_ERR ** 2) / S.STEPS), abs=1e-12)
    assert m['position_error_max_m'] == pytest.approx(0.5)
    m = analysis.compute_metrics(series, window_start=1e6)
    assert m['position_error_rms_m'] is None and m['error_samples'] == 0


def test_rpy_matches_geometry():
    rng = np.random.default_rng(3)
    q = rng.normal(size=(50, 4))
    got = analysis.rpy(q)
    want = np.array([geometry.roll_pitch_yaw(geometry.quaternion_to_rotation(x)) for x in q])
    np.testing.assert_allclose(got, want, atol=1e-12)
    np.testing.assert_allclose(analysis.rotation_angle(q, q), 0.0, atol=1e-6)


def test_cli_two_bags_side_by_side(bags, tmp_path, capsys):
    out = tmp_path / 'out'
    assert analysis.main([str(bags[0]), str(bags[1]), '--out', str(out)]) == 0
    printed = capsys.readouterr().out
    doc = json.loads((out / 'metrics.json').read_text())
    assert [r['label'] for r in doc['runs']] == ['with CBF', 'without CBF']
    without = doc['runs'][1]
    assert without['cbf'] is False and without['cbf_active_steps'] == 0
    assert without['corrected_steps_cbf_disabled'] == 70    # active flags with QP_DISABLED
    assert without['qp_solves'] == 0 and without['qp_solve_time_median_s'] is None
    assert without['position_error_rms_m'] == pytest.approx(S.POS_ERR, abs=1e-12)
    names = {'position.png', 'attitude.png', 'tracking_error.png', 'separation_23.png',
             'separations.png', 'barrier.png', 'tensions.png'}
    assert {p.name for p in out.glob('*.png')} == names
    assert all((out / n).stat().st_size > 20_000 for n in names)
    for text in ('RMS position error [m]', 'min D 2-3 [m]', 'QP solve p99 [us]', 'with CBF',
                 'without CBF', 'messages /uav3/safety_status', str(out / 'metrics.json')):
        assert text in printed
    assert analysis.format_table(doc['runs'], markdown=True).startswith('| metric | with CBF |')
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
    f = broken / 'broken_0.mcap'
    f.write_bytes(b'\x89MCAP0\r\n' + b'\0' * 64)
    assert analysis.main([str(broken), '--no-figures']) == 1
    err = capsys.readouterr().err
    assert str(broken) in err and 'repair' in err
    with pytest.raises(SystemExit):
        analysis.main([str(broken), '--window-start', '-1'])


def test_a_bag_without_the_payload_is_explained(tmp_path):
    path = tmp_path / 'other'
    with bag.BagWriter(path) as w:
        w.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    with pytest.raises(bag.BagError, match='no /payload/state'):
        analysis.analyze([path], tmp_path / 'o', figures=False)
