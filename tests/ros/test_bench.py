"""The bench's measurement pipeline works end to end (not its speed: that is what the bench
prints): one short lockstep run per variant gives a pace, hop latencies measured where the
messages arrive, CPU per node, and every target line. Lockstep only, and no figure is compared
with a target, so the test shares the machine with the others."""

import json
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_bench_measures_the_graph(ros, tmp_path):
    out = tmp_path / 'bench.json'
    r = subprocess.run([sys.executable, '-m', 'cbf_transport_bench.bench', '--repeats', '1',
                        '--lockstep-duration', '0.5', '--rates', '200', '--realtime-rates', '--layouts', 'per_uav', 'team',
                        '--json', str(out)],
                       env=ros.env, capture_output=True, text=True, timeout=400)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    doc = json.loads(out.read_text())
    assert doc['inprocess']['rtf']['median'] > 0
    fl = doc['floor']
    assert fl['bytes'] > 500 and fl['one_way_us']['median'] > 0
    assert fl['publish_cpu_us']['median'] > 0 and fl['take_cpu_us']['median'] > 0
    for variant in ('graph', 'recording'):
        g = doc['lockstep']['200'][variant]
        assert g['rtf']['median'] > 0
        for hop in ('plant_to_allocator', 'allocator_to_uav', 'uav_to_plant'):
            h = g['hops_us'][hop]['median']['median']
            assert h is not None and 0 < h < 1e6, (variant, hop, h)
        assert {'simulator', 'allocator', 'uav1', 'uav2', 'uav3'} <= set(g['cpu_us']), g['cpu_us']
        # one team state in and its commands out per step: the layout's delivery counts
        assert g['takes']['allocator']['median'] == pytest.approx(1.0, abs=0.02)
        assert g['takes']['uav2']['median'] == pytest.approx(2.0, abs=0.02)
        assert g['takes']['simulator']['median'] == pytest.approx(3.0, abs=0.05)
        assert g['publishes']['uav1']['median'] == pytest.approx(2.0 if variant == 'recording' else 1.0, abs=0.05)
    assert 'recorder' in doc['lockstep']['200']['recording']['cpu_us']
    # the team layout: the allocator publishes one command message a step instead of one per UAV,
    # the recorder takes two fewer; each UAV still takes its state and one command message
    per_uav, team = doc['layouts']['per_uav']['200'], doc['layouts']['team']['200']
    assert per_uav['graph']['publishes']['allocator']['median'] == pytest.approx(3.0, abs=0.05)
    assert team['graph']['publishes']['allocator']['median'] == pytest.approx(1.0, abs=0.05)
    assert team['graph']['takes']['uav3']['median'] == pytest.approx(2.0, abs=0.02)
    assert per_uav['recording']['takes']['recorder']['median'] - team['recording']['takes']['recorder']['median'] \
        == pytest.approx(2.0, abs=0.1)
    assert "Layouts of the allocator's commands side by side" in r.stdout
    for what in ('Floor of this layout', 'graph lockstep real-time factor at 200 Hz',
                 'worst hop median / one-way floor', 'lockstep step wall time', 'messages taken, published'):
        assert what in r.stdout
    assert 'without_estimator' not in doc and 'graph with the estimator node' not in r.stdout   # sensors off
    # with sensors on the bench adds the graph without the estimator; the report prints the ratio
    doc['without_estimator'] = {'200': {'rtf': {'median': 2 * doc['lockstep']['200']['graph']['rtf']['median']}}}
    from cbf_transport_bench import bench
    text = bench.report(doc)
    assert 'against the same graph without it in this run' in text and 'ratio 0.50' in text, text[-2000:]
    rep = subprocess.run([sys.executable, '-m', 'cbf_transport_bench.bench', '--report', str(out)],
                         env=ros.env, capture_output=True, text=True, timeout=60)
    assert rep.returncode == 0 and 'graph lockstep real-time factor at 200 Hz' in rep.stdout, rep.stderr
    bad = tmp_path / 'bad.json'
    bad.write_text('{"inprocess": 1}')
    rep = subprocess.run([sys.executable, '-m', 'cbf_transport_bench.bench', '--report', str(bad)],
                         env=ros.env, capture_output=True, text=True, timeout=60)
    assert rep.returncode == 2 and 'pass a file written by --json' in rep.stderr
