"""Bag -> Flight -> marker steps, and cbf_animate: frame count, formats, named errors (synthetic bags)."""

from __future__ import annotations

import json
import math

import bagsynth as S
import numpy as np
import pytest
from PIL import Image

from cbf_transport_common import separation
from cbf_transport_common.validation import ConfigError
from cbf_transport_scenario.options import default_config
from cbf_transport_scenario.scenario_file import load_config
from cbf_transport_viz import animate
from cbf_transport_viz import bag_scene as scene

STEPS = 120      # 2.4 s of the synthetic run


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('runs')
    S.write_synthetic_run(root / 'cbf' / 'bag', cbf=True, steps=STEPS)
    S.write_synthetic_run(root / 'nocbf' / 'bag', cbf=False, steps=STEPS)
    return root / 'cbf' / 'bag', root / 'nocbf' / 'bag'


def test_a_flight_row_is_the_step_the_markers_draw(bags):
    f, system, source = scene.load_view(bags[0])
    assert f.steps == STEPS and f.n == 3 and f.label.startswith('with CBF')
    assert 'stored in' in source and system.n == 3
    assert system.cone_half_angle == S.THETA_C and system.uav_size == S.UAV_SIZE
    np.testing.assert_allclose(f.cable_length, 1.0)
    assert f.log_time_ns.shape == (STEPS,) and np.all(np.diff(f.log_time_ns) > 0)
    k = np.arange(STEPS)
    p23 = f.pairs.index((2, 3))
    np.testing.assert_allclose(f.D[:, p23], 0.3 + 0.4 * np.cos(2 * math.pi * k / STEPS), atol=1e-9)
    assert set(np.unique(f.D_kind)) == {separation.UAV_UAV}, 'the synthetic UAVs fly level'
    step = scene.step_of(f, 10)
    # attachment point = x_i - l_i q_i; the synthetic UAVs fly 1.2 m above the payload on 1 m cables
    np.testing.assert_allclose(step.attachment_points[:, 2] - f.x[10, 2], 1.2 - f.q[10, :, 2], atol=1e-12)
    np.testing.assert_allclose(step.barrier, [S.H[1], S.H[2], S.H[3]], atol=1e-12)
    assert len(step.separations) == 3 and step.stamp_ns == 10 * int(S.DT * 1e9)
    assert scene.index_at(f, 0.05) == 2 and scene.index_at(f, 99.0) == STEPS - 1
    ref = scene.reference_of(f, system)
    np.testing.assert_allclose(ref[:, 0], f.t, atol=1e-9)


def test_system_and_path_are_read_from_the_stored_scenario(tmp_path):
    cfg = load_config(default_config(), {'system': {'cone_half_angle': 0.25, 'uav_size': 0.18},
                                         'run': {'duration': 4.0}})
    sc = json.loads(json.dumps(cfg.resolved()))        # as the recorder stores it
    assert len(sc['system']['attachment_points']) == 3 * cfg.system.n, 'flattened rows'
    system = scene.system_of(sc)
    assert system.cone_half_angle == 0.25 and system.uav_size == 0.18
    np.testing.assert_array_equal(system.attachment_points, cfg.system.attachment_points)
    np.testing.assert_array_equal(system.payload_inertia, cfg.system.payload_inertia)
    path = scene.planned_path(sc)
    traj = cfg['trajectory']
    assert path.shape == (int(round(4.0 / scene.PATH_DT)) + 1, 3)
    for t in (0.0, 1.3, 4.0):
        np.testing.assert_allclose(path[int(round(t / scene.PATH_DT))], traj.at(t).x, atol=1e-12)
    sc['system']['uav_size'] = -1.0
    with pytest.raises(ConfigError, match='uav_size'):
        scene.system_of(sc)


def test_animation_writes_the_requested_frames(bags, tmp_path, capsys):
    out = tmp_path / 'clip.gif'
    rc = animate.main([str(bags[0]), str(bags[1]), '--out', str(out), '--start', '0.4',
                       '--length', '1.2', '--fps', '5', '--speed', '0.5', '--width', '320'])
    assert rc == 0, capsys.readouterr().err
    want = math.floor(1.2 * 5 / 0.5)          # 12 frames of 0.1 s of plant time
    with Image.open(out) as img:
        assert img.n_frames == want
        assert img.size[0] == 320
    err = capsys.readouterr().err
    assert f'frame {want} of {want}' in err and 'ETA' in err


def test_png_is_one_frame(bags, tmp_path):
    out = tmp_path / 'frame.png'
    assert animate.main([str(bags[0]), '--out', str(out), '--start', '1.0', '--width', '300']) == 0
    with Image.open(out) as img:
        assert img.size == (300, 240)


@pytest.mark.parametrize('args, code, words', [
    (['--fps', '0'], 2, '--fps'),
    (['--speed', '-1'], 2, '--speed'),
    (['--width', '50'], 2, '--width'),
    (['--end', '1', '--length', '1'], 2, '--end or --length'),
    (['--start', '50'], 2, '--start 50'),
    (['--start', '1', '--end', '0.5'], 2, 'after --start'),
    (['--out', 'OUT/clip.avi'], 2, 'unknown format'),
    (['--out', 'OUT/nowhere/clip.gif'], 2, 'does not exist'),
    (['--labels', 'a', 'b'], 2, '--labels'),
])
def test_bad_options_are_named(bags, tmp_path, capsys, args, code, words):
    args = [a.replace('OUT', str(tmp_path)) for a in args]
    if '--out' not in args:
        args += ['--out', str(tmp_path / 'x.gif')]
    assert animate.main([str(bags[0]), *args]) == code
    assert words in capsys.readouterr().err


def test_bad_bag_and_missing_ffmpeg_are_named(bags, tmp_path, capsys, monkeypatch):
    assert animate.main([str(tmp_path / 'nobag'), '--out', str(tmp_path / 'x.gif')]) == 1
    err = capsys.readouterr().err
    assert 'nobag' in err and 'does not exist' in err
    assert animate.main([str(bags[0])] * 3 + ['--out', str(tmp_path / 'x.gif')]) == 2
    assert '3 bags' in capsys.readouterr().err
    monkeypatch.setattr(animate.shutil, 'which', lambda name: None)
    assert animate.main([str(bags[0]), '--out', str(tmp_path / 'x.mp4')]) == 2
    assert 'apt-get install ffmpeg' in capsys.readouterr().err


def test_gif_palette_keeps_the_barrier_colours():
    from PIL import Image

    from cbf_transport_viz import markers as mk
    frame = Image.new('RGB', (64, 64), (255, 255, 255))
    cols = animate.gif_palette(frame, mk.MarkerStyle())
    assert len(cols) <= 256 and len(set(cols)) == len(cols)
    for h in (0.0, 0.25, 0.5, 1.0):
        rgb = tuple(int(round(255 * c)) for c in mk.barrier_color(h, 1.0))
        assert min(sum((a - b) ** 2 for a, b in zip(rgb, c)) for c in cols) <= 3 * 6 ** 2
