"""Bags: round trip of every custom type, readers without the workspace, SIGKILL survival, errors."""

from __future__ import annotations

import json
import os
import random
import signal
import struct
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from bagsynth import clean_env, fill, write_synthetic_run

from cbf_transport_common import topics as T
from cbf_transport_recording import bag

ROOT = Path(__file__).resolve().parents[2]
VENV_PYTHON = Path(os.environ.get('CBF_VENV', ROOT / 'ros2_ws' / '.venv')) / 'bin' / 'python'   # as ros2_ws/cbf picks it
STORAGES = ['mcap', 'sqlite3']

# Runs in a process with no workspace: only the venv's packages (rosbags, mcap, mcap_ros2).
CLEAN_READER = textwrap.dedent('''
    import json, sys
    from pathlib import Path
    out = {'importable': []}
    for mod in ('cbf_transport_msgs', 'cbf_transport_recording', 'cbf_transport_common'):
        try:
            __import__(mod)
            out['importable'].append(mod)
        except ImportError:
            pass
    path = Path(sys.argv[1])
    from rosbags.highlevel import AnyReader
    def probe(m):
        d = {}
        if hasattr(m, 'header'):
            d['frame_id'] = m.header.frame_id
            d['stamp'] = [m.header.stamp.sec, m.header.stamp.nanosec]
        if hasattr(m, 'pairs'):
            d['distances'] = [p.distance for p in m.pairs]
        if hasattr(m, 'position'):
            d['position'] = [m.position.x, m.position.y, m.position.z]
        return d
    with AnyReader([path]) as r:
        out['anyreader_types'] = sorted({c.msgtype for c in r.connections})
        counts, first = {}, {}
        for c, ts, raw in r.messages():
            m = r.deserialize(raw, c.msgtype)
            counts[c.topic] = counts.get(c.topic, 0) + 1
            first.setdefault(c.topic, probe(m))
        out['anyreader_counts'], out['anyreader_first'] = counts, first
    from ruamel.yaml import YAML
    meta = YAML(typ='safe').load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    if meta['storage_identifier'] == 'mcap':
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory
        schemas, counts, first = set(), {}, {}
        for name in meta['relative_file_paths']:
            with open(path / name, 'rb') as f:
                reader = make_reader(f, decoder_factories=[DecoderFactory()])
                schemas |= {s.name for s in reader.get_summary().schemas.values()}
                for schema, channel, message, decoded in reader.iter_decoded_messages():
                    counts[channel.topic] = counts.get(channel.topic, 0) + 1
                    first.setdefault(channel.topic, probe(decoded))
        out['mcap_types'] = sorted(schemas)
        out['mcap_counts'], out['mcap_first'] = counts, first
    print(json.dumps(out))
''')


def read_in_clean_env(path: Path, tmp: Path) -> dict:
    env = clean_env(tmp)
    assert 'AMENT_PREFIX_PATH' not in env and 'PYTHONPATH' not in env
    res = subprocess.run([str(VENV_PYTHON), '-c', CLEAN_READER, str(path)], env=env, cwd=tmp,
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


def _all_types_bag(path: Path, storage: str, *, per_type: int = 3, merge: bool = True):
    """Every custom type on its own topic, ``per_type`` messages each, in two segments (a flush
    after the second message of every topic). Returns (raw bytes, messages) per topic."""
    store = bag.make_typestore()
    rng = random.Random(7)
    written: dict[str, list[bytes]] = {}
    msgs: dict[str, list] = {}
    with bag.BagWriter(path, storage=storage, flush_interval=3600, merge_on_close=merge) as w:
        for typ in bag.CUSTOM_TYPES:
            w.add_topic('/test/' + typ.split('/')[-1], typ)
        for k in range(per_type):
            if k == 2:
                w.flush()            # two segments: the merge and the split both work
            for typ in bag.CUSTOM_TYPES:
                topic = '/test/' + typ.split('/')[-1]
                msg = fill(store, typ, rng)
                raw = bytes(store.serialize_cdr(msg, typ))
                w.write(topic, raw, 1000 + k)
                written.setdefault(topic, []).append(raw)
                msgs.setdefault(topic, []).append(msg)
    return written, msgs


@pytest.mark.parametrize('storage', STORAGES)
def test_round_trip_every_custom_type(tmp_path, storage):
    path = tmp_path / 'rt'
    written, msgs = _all_types_bag(path, storage)
    store = bag.make_typestore()
    from rosbags.highlevel import AnyReader
    got: dict[str, list[bytes]] = {}
    with AnyReader([path]) as r:
        assert {c.msgtype for c in r.connections} == set(bag.CUSTOM_TYPES)
        for c, _, raw in r.messages():
            got.setdefault(c.topic, []).append(bytes(raw))
            msg = r.deserialize(raw, c.msgtype)
            # the bag's own definitions decode to the same fields as the project's typestore
            assert bytes(store.serialize_cdr(msg, c.msgtype)) == bytes(raw)
    assert got == written
    # fields intact through load_run too
    run = bag.load_run(path)
    for typ in bag.CUSTOM_TYPES:
        topic = '/test/' + typ.split('/')[-1]
        first = msgs[topic][0]
        d = run[topic]
        assert d.count == 3
        if hasattr(first, 'header'):
            assert d['header.frame_id'][0] == first.header.frame_id
            assert d['stamp_ns'][0] == first.header.stamp.sec * 10**9 + first.header.stamp.nanosec
    sep = fill(store, 'cbf_transport_msgs/msg/Separations', random.Random(0))
    assert len(sep.pairs) == 3
    assert run['/test/Separations']['pairs.distance'].shape == (3, 3)
    assert run['/test/PlantStatus']['stopped_uavs'].shape == (3, 3)
    assert run['/test/TeamState'].vec('payload_position').shape == (3, 3)
    assert run['/test/TeamState'].quat('payload_orientation').shape == (3, 4)
    assert run['/test/TeamState']['uavs.cable_direction.z'].shape == (3, 3)
    assert run.clean_close is True and not run.problems


@pytest.mark.parametrize('storage', STORAGES)
def test_bag_opens_without_the_workspace(tmp_path, storage):
    path = tmp_path / 'clean'
    written, _ = _all_types_bag(path, storage, merge=(storage == 'mcap'))
    out = read_in_clean_env(path, tmp_path)
    assert out['importable'] == [], 'the reader process must not see the workspace'
    assert set(out['anyreader_types']) == set(bag.CUSTOM_TYPES)
    assert out['anyreader_counts'] == {t: len(v) for t, v in written.items()}
    if storage == 'mcap':
        assert set(bag.CUSTOM_TYPES) <= set(out['mcap_types'])
        assert out['mcap_counts'] == out['anyreader_counts']
        assert out['mcap_first'] == out['anyreader_first']
        assert len(out['mcap_first']['/test/Separations']['distances']) == 3


def test_split_bag_without_merge_reads_the_same(tmp_path):
    path = tmp_path / 'split'
    written, _ = _all_types_bag(path, 'mcap', merge=False)
    files = sorted(p.name for p in path.glob('*.mcap'))
    assert files == ['split_0.mcap', 'split_1.mcap']
    out = read_in_clean_env(path, tmp_path)
    assert out['mcap_counts'] == out['anyreader_counts'] == {t: len(v) for t, v in written.items()}


@pytest.mark.parametrize('storage', STORAGES)
def test_a_bag_of_one_segment_has_the_merged_name_too(tmp_path, storage):
    """A clean close gives ``<name><ext>`` however many flushes the run took (one segment, as a
    short run within one flush interval has, is renamed; the recorder's test saw ``run_0.mcap``)."""
    path = tmp_path / 'one'
    with bag.BagWriter(path, storage=storage, flush_interval=3600) as w:
        w.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        store = bag.make_typestore()
        clock = store.types['rosgraph_msgs/msg/Clock'](store.types['builtin_interfaces/msg/Time'](sec=1, nanosec=0))
        for k in range(3):
            w.write('/clock', bytes(store.serialize_cdr(clock, 'rosgraph_msgs/msg/Clock')), 1000 + k)
    ext = '.mcap' if storage == 'mcap' else '.db3'
    assert sorted(p.name for p in path.glob('*' + ext)) == ['one' + ext]
    run = bag.load_run(path)
    assert run.clean_close and not run.problems and run.counts == {'/clock': 3}


WRITER_CHILD = textwrap.dedent('''
    import json, mmap, struct, sys, time
    from cbf_transport_recording import bag
    path, storage, interval, rate, counter = sys.argv[1], sys.argv[2], float(sys.argv[3]), \\
        float(sys.argv[4]), sys.argv[5]
    store = bag.make_typestore()
    M = store.types
    P = 'geometry_msgs/msg/PointStamped'
    S = 'cbf_transport_msgs/msg/Separations'
    w = bag.BagWriter(path, storage=storage, flush_interval=interval)
    w.add_topic('/point', P)
    w.add_topic('/separations', S)
    cf = open(counter, 'r+b')
    mm = mmap.mmap(cf.fileno(), 16)
    V, Q = M['geometry_msgs/msg/Vector3'], M['geometry_msgs/msg/Quaternion']
    def hdr(k):
        return M['std_msgs/msg/Header'](stamp=M['builtin_interfaces/msg/Time'](sec=k, nanosec=0),
                                         frame_id='world')
    k, flushes, t0 = 0, 0, time.monotonic()
    print('READY', flush=True)
    while True:
        m = M[P](header=hdr(k), point=M['geometry_msgs/msg/Point'](x=k, y=0.0, z=0.0))
        w.write('/point', store.serialize_cdr(m, P))
        s = M[S](header=hdr(k), pairs=[M['cbf_transport_msgs/msg/SeparationPair'](
            i=2, j=3, distance=0.001 * k, kind=0)])
        w.write('/separations', store.serialize_cdr(s, S))
        k += 1
        mm[:16] = struct.pack('<qq', *w.counts.values())
        if w.flushes != flushes:
            flushes = w.flushes
            print('FLUSH', json.dumps(w.flushed_counts), flush=True)
        time.sleep(max(0.0, t0 + k / rate - time.monotonic()))
''')


@pytest.mark.timeout(60)
@pytest.mark.parametrize('storage', STORAGES)
def test_writer_survives_sigkill(tmp_path, storage):
    """A writer SIGKILLed mid-run leaves a bag holding every message up to its last flush."""
    path = tmp_path / 'killed'
    counter = tmp_path / 'counter'
    counter.write_bytes(b'\0' * 16)
    interval, rate = 0.25, 300.0
    proc = subprocess.Popen([sys.executable, '-c', WRITER_CHILD, str(path), storage,
                             str(interval), str(rate), str(counter)],
                            stdout=subprocess.PIPE, text=True)
    flushed = []
    try:
        deadline = time.monotonic() + 30
        for line in proc.stdout:
            if line.startswith('FLUSH'):
                flushed.append(json.loads(line.split(' ', 1)[1]))
                if len(flushed) == 4:
                    break
            assert time.monotonic() < deadline, 'writer child too slow'
        assert len(flushed) == 4, f'writer child stopped early (exit {proc.poll()})'
        # kill once the open segment holds unflushed messages (about half-way to the next flush)
        target = flushed[-1]['/point'] + int(rate * interval / 2)
        while struct.unpack('<q', counter.read_bytes()[:8])[0] < target:
            assert time.monotonic() < deadline and proc.poll() is None, 'writer child stalled'
            time.sleep(0.005)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        rest = proc.stdout.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    flushed += [json.loads(x.split(' ', 1)[1]) for x in rest.splitlines() if x.startswith('FLUSH')]
    assert proc.returncode == -signal.SIGKILL
    written = dict(zip(['/point', '/separations'],
                       struct.unpack('<qq', counter.read_bytes()[:16])))
    last = flushed[-1]
    assert last['/point'] > 0
    assert written['/point'] > last['/point'], 'kill came after a flush'
    # the bag opens as it is, with exactly the flushed messages (or, if the kill fell between a
    # flush and its announcement on stdout, with that later flush: more, still a prefix)
    run = bag.load_run(path)
    # (the child updates its counter after each pair of writes: it may lag one message)
    assert run.counts == last or (
        last['/point'] < run.counts['/point'] <= written['/point'] + 1), \
        (run.counts, flushed, written)
    last = run.counts
    seq = run['/point']['point.x']
    np.testing.assert_array_equal(seq, np.arange(last['/point']))
    np.testing.assert_array_equal(run['/separations']['header.stamp.sec'],
                                  np.arange(last['/separations']))
    assert any('open segment' in p for p in run.problems)
    assert run.clean_close is False
    out = read_in_clean_env(path, tmp_path)
    assert out['anyreader_counts'] == last
    if storage == 'mcap':
        assert out['mcap_counts'] == last
    lost = max(0, written['/point'] - last['/point'])
    print(f'\n[{storage}] flush {interval} s at {rate:.0f} msg/s: written '
          f'{written["/point"]}, survived {last["/point"]}, lost {lost}')
    assert lost <= rate * interval * 2
    # repair removes the dead segment; the counts stay
    report = bag.repair_bag(path)
    assert any(r.startswith('.open_') for r in report['removed'])
    assert report['counts'] == last
    assert bag.load_run(path).counts == last
    assert not any(p.name.startswith('.open_') for p in path.iterdir())


def test_repair_adds_a_segment_renamed_but_not_yet_listed(tmp_path):
    """A kill between the segment's rename and the metadata rewrite loses nothing after repair."""
    path = tmp_path / 'gap'
    _all_types_bag(path, 'mcap', merge=False)
    meta = (path / 'metadata.yaml').read_text()
    from ruamel.yaml import YAML
    y = YAML(typ='safe').load(meta)
    info = y['rosbag2_bagfile_information']
    info['relative_file_paths'] = info['relative_file_paths'][:1]     # as before the rewrite
    info['files'] = info['files'][:1]
    from io import StringIO
    s = StringIO()
    YAML(typ='safe').dump(y, s)
    (path / 'metadata.yaml').write_text(s.getvalue())
    assert bag.load_run(path).counts['/test/TeamState'] == 2
    bag.repair_bag(path)
    assert bag.load_run(path).counts['/test/TeamState'] == 3


def test_missing_and_corrupt_bags_give_clear_errors(tmp_path):
    with pytest.raises(bag.BagError, match=r'does not exist.*metadata\.yaml') as e:
        bag.load_run(tmp_path / 'nope')
    assert str(tmp_path / 'nope') in str(e.value)
    (tmp_path / 'empty').mkdir()
    with pytest.raises(bag.BagError, match='not a rosbag2 bag'):
        bag.load_run(tmp_path / 'empty')
    path = tmp_path / 'corrupt'
    _all_types_bag(path, 'mcap')
    (path / 'metadata.yaml').write_text('rosbag2_bagfile_information: [::: not yaml')
    with pytest.raises(bag.BagError, match='repair') as e:
        bag.load_run(path)
    assert str(path) in str(e.value)
    # a truncated storage file
    path2 = tmp_path / 'truncated'
    _all_types_bag(path2, 'mcap')
    f = path2 / 'truncated.mcap'
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    with pytest.raises(bag.BagError, match='cannot read bag') as e:
        bag.load_run(path2)
    assert str(path2) in str(e.value)
    # and the CLI says it in one line with exit status 1
    res = subprocess.run([sys.executable, '-m', 'cbf_transport_recording.bag', 'info',
                          str(tmp_path / 'nope')], capture_output=True, text=True)
    assert res.returncode == 1 and 'error:' in res.stderr


def test_writer_refuses_bad_arguments(tmp_path):
    (tmp_path / 'exists').mkdir()
    with pytest.raises(bag.BagError, match='exists already'):
        bag.BagWriter(tmp_path / 'exists')
    with pytest.raises(bag.BagError, match='storage'):
        bag.BagWriter(tmp_path / 'a', storage='rosbag1')
    with pytest.raises(bag.BagError, match='flush_interval'):
        bag.BagWriter(tmp_path / 'b', flush_interval=0)
    w = bag.BagWriter(tmp_path / 'c')
    with pytest.raises(bag.BagError, match='unknown to the bag typestore'):
        w.add_topic('/x', 'nope_msgs/msg/Nope')
    with pytest.raises(bag.BagError, match='add_topic first'):
        w.write('/y', b'')
    w.close()


def test_empty_bag_lists_its_topics(tmp_path):
    path = tmp_path / 'nothing'
    with bag.BagWriter(path) as w:
        w.add_topic('/team/state', 'cbf_transport_msgs/msg/TeamState')
    run = bag.load_run(path)
    assert run.counts == {'/team/state': 0}
    assert run.msgtypes == {'/team/state': 'cbf_transport_msgs/msg/TeamState'}


def test_synthetic_run_writes_every_graph_topic(tmp_path):
    counts = write_synthetic_run(tmp_path / 'syn', steps=20)
    assert bag.bag_counts(tmp_path / 'syn') == counts
    per_step = {**T.control_topics(3), **T.telemetry_topics(3)}
    assert len(per_step) == 3 + 3 * 3 and {t: counts[t] for t in per_step} == dict.fromkeys(per_step, 20)
    assert set(counts) == set(T.graph_topics(3))
    assert all(counts[t] == 0 for t in T.reference_topics())      # no live path was sent


def test_bag_with_marker_arrays_loads(tmp_path):
    """Sequences inside sequences (a MarkerArray's markers, each with its own points) load as
    object arrays, and a run's bag that also holds the 3D scene still gives its Flight."""
    from scenes import SYSTEM, make_step

    from cbf_transport_analysis.run_arrays import flight_from_bag
    from cbf_transport_common import topics as T
    from cbf_transport_viz import markers as mk
    from cbf_transport_viz.marker_cdr import marker_array_bytes

    path = tmp_path / 'run'
    write_synthetic_run(path, steps=10)
    ref = np.c_[np.linspace(0, 5, 9), np.zeros(9), np.zeros(9)]
    frames = [mk.flight_markers(make_step(seed=k), SYSTEM, reference_path=ref[:k + 2],
                                style=mk.MarkerStyle(d_show=0.0 if k % 2 else 10.0)) for k in range(3)]
    with_markers = tmp_path / 'markers'
    with bag.BagWriter(with_markers, flush_interval=3600) as w:
        w.add_topic(T.VIZ_MARKERS, 'visualization_msgs/msg/MarkerArray')
        w.add_topic(T.TEAM_STATE, 'cbf_transport_msgs/msg/TeamState')
        for k, f in enumerate(frames):
            w.write(T.VIZ_MARKERS, marker_array_bytes(f), k + 1)
    run = bag.load_run(with_markers)
    m = run[T.VIZ_MARKERS]
    assert m.count == 3
    assert [len(ns) for ns in m['markers.ns']] == [len(f) for f in frames]
    for k, f in enumerate(frames):
        ref_k = next(j for j, x in enumerate(f) if x.ns == 'reference')
        np.testing.assert_array_equal(m['markers.points.x'][k][ref_k], ref[:k + 2, 0])
        assert list(m['markers.ns'][k]) == [x.ns for x in f]
    # the graph's bag with the scene in it: the Flight reads past the markers
    store = bag.make_typestore()
    merged = tmp_path / 'merged'
    src = bag.load_run(path)
    with bag.BagWriter(merged, flush_interval=3600, custom_data=src.custom_data) as w:
        from rosbags.highlevel import AnyReader
        with AnyReader([path], default_typestore=store) as reader:
            for c in reader.connections:
                w.add_topic(c.topic, c.msgtype)
            w.add_topic(T.VIZ_MARKERS, 'visualization_msgs/msg/MarkerArray')
            for c, ts, raw in reader.messages():
                w.write(c.topic, raw, ts)
        for k, f in enumerate(frames):
            w.write(T.VIZ_MARKERS, marker_array_bytes(f), k + 5)
    assert bag.load_run(merged)[T.VIZ_MARKERS].count == 3
    assert flight_from_bag(merged).steps == flight_from_bag(path).steps
