"""cbf_sweep: runs on a Dask LocalCluster equal direct reference runs, resume, named errors."""

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from cbf_transport_analysis.metrics import verdict
from cbf_transport_common.paramfile import merge
from cbf_transport_inprocess.closed_loop import run
from cbf_transport_jobs import sweep
from cbf_transport_jobs.sweep_plan import SweepError, flat_metrics, is_timing, make_plan, row_of
from cbf_transport_scenario.scenario_file import config_from_data

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / 'config' / 'paper.yaml'


def _direct(plan, spec) -> dict:
    """The run of ``spec`` computed here, directly, as a row of the table."""
    cfg = config_from_data(merge(plan.data, spec.overrides), plan.config)
    return row_of(spec, {'metrics': run(cfg).metrics(cfg.run.window_start)})


def _assert_same_row(got: dict, want: dict):
    cols = [c for c in want if not is_timing(c)]
    assert len(cols) > 40
    for c in cols:
        a, b = got[c], want[c]
        if isinstance(b, float) and math.isnan(b):
            assert isinstance(a, float) and math.isnan(a), c
        else:
            assert a == b, f'{c}: sweep {a!r}, direct {b!r}'


def test_four_runs_on_two_workers_write_four_rows_equal_to_direct_runs(tmp_path):
    out = tmp_path / 'sw'
    argv = ['--config', str(PAPER), '--grid', 'trajectory.speed=0.7,1.0', '--cbf', 'both',
            '--duration', '1.0', '--workers', '2', '--out', str(out), '--quiet']
    from figcheck import lines_of, saved_figures
    with saved_figures() as figs:
        assert sweep.main(argv) == 0
    df = pd.read_parquet(out / 'sweep.parquet')
    assert len(df) == 4 and len(pd.read_csv(out / 'sweep.csv')) == 4
    assert sorted(zip(df['trajectory.speed'], df['cbf'])) == [(0.7, False), (0.7, True), (1.0, False), (1.0, True)]
    assert len(list((out / 'runs').glob('*.json'))) == 4
    rep = json.loads((out / 'report.json').read_text())
    assert rep['computed'] == 4 and rep['workers'] == 2 and rep['failed'] == 0
    plan = make_plan(PAPER, ['trajectory.speed=0.7,1.0'], cbf='both', duration=1.0)
    rows = df.to_dict('records')
    for spec, got in zip(plan.runs, rows):
        assert got['run_key'] == spec.key
        _assert_same_row(got, _direct(plan, spec))
    # the figure against the swept key shows the success rate of each CBF setting at each speed
    rate = lines_of(figs['sweep_trajectory_speed.png'], 'success rate')
    assert len(rate) == 2 and all(list(ln.get_xdata()) == [0.7, 1.0] for ln in rate)
    got = sorted(tuple(ln.get_ydata()) for ln in rate)
    want = sorted(tuple(df[df['cbf'] == c].sort_values('trajectory.speed')['success'].astype(float)) for c in (True, False))
    assert got == want, (got, want)


def test_the_cluster_listens_on_loopback_only():
    """Every listening socket of this process and its children (scheduler, its HTTP server,
    nannies, workers) is bound to 127.0.0.1."""
    import psutil
    cluster = sweep.local_cluster(2)
    try:
        assert cluster.scheduler_address.startswith('tcp://127.0.0.1:')
        assert len(cluster.scheduler.workers) == 2
        assert all(w.startswith('tcp://127.0.0.1:') for w in cluster.scheduler.workers)
        me = psutil.Process()
        procs = [me] + me.children(recursive=True)
        listening = [c.laddr for p in procs for c in p.net_connections('inet') if c.status == psutil.CONN_LISTEN]
        assert len(listening) >= 5     # scheduler, HTTP, 2 nannies, 2 workers
        assert {a.ip for a in listening} == {'127.0.0.1'}, listening
    finally:
        cluster.close()


def test_an_existing_scheduler_is_used_and_left_running(tmp_path):
    cluster = sweep.local_cluster(1)
    try:
        out = tmp_path / 'sw'
        argv = ['--config', str(PAPER), '--grid', 'disturbances.scale=0.5,1', '--cbf', 'on', '--duration', '1.0',
                '--scheduler', cluster.scheduler_address, '--out', str(out), '--quiet', '--no-figures']
        assert sweep.main(argv) == 0
        rep = json.loads((out / 'report.json').read_text())
        assert rep['computed'] == 2 and rep['workers'] == 1 and rep['scheduler'] == cluster.scheduler_address
        assert len(cluster.scheduler.workers) == 1          # the sweep did not close the cluster
        assert sweep.main(argv[:-4] + ['--workers', '2', '--scheduler', cluster.scheduler_address,
                                       '--out', str(out)]) == sweep.EXIT_CONFIG
    finally:
        cluster.close()


def test_a_killed_worker_loses_nothing_and_seeds_repeat(tmp_path):
    """SIGKILL a busy worker after the first result: its run is recomputed elsewhere, every run
    has its row, and each equals the direct run with the same seed (random disturbances)."""
    plan = make_plan(PAPER, ['disturbances.scale=1,2'], seeds=2, cbf='on', duration=1.5,
                     sets={'disturbances': {'profile': 'random'}})
    assert len(plan.runs) == 4 and len({r.key for r in plan.runs}) == 4
    killed = []

    def kill_busy_worker(res, client):
        if killed:
            return
        busy = {w: ks for w, ks in client.processing().items() if ks}
        if not busy:
            return
        pids = client.run(os.getpid, workers=[next(iter(busy))])
        for pid in pids.values():
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    oc = sweep.run_plan(plan, tmp_path, workers=2, progress=False, on_result=kill_busy_worker)
    assert killed, 'no worker was busy after the first result'
    assert not oc.errors and oc.computed == 4
    df = sweep.table(plan, oc)
    assert len(df) == 4
    rows = df.to_dict('records')
    for spec, got in zip(plan.runs, rows):
        _assert_same_row(got, _direct(plan, spec))
    # different seeds are different disturbance profiles
    assert rows[0]['min_D'] != rows[1]['min_D']


def test_an_interrupted_sweep_resumes_and_computes_only_the_missing_runs(tmp_path):
    out = tmp_path / 'sw'
    argv = ['--config', str(PAPER), '--grid', 'disturbances.scale=0.5,1,1.5,2,2.5,3', '--cbf', 'both',
            '--duration', '2.0', '--workers', '1', '--out', str(out), '--no-figures']
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    p = subprocess.Popen([sys.executable, '-m', 'cbf_transport_jobs.sweep', *argv], env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 120
        while len(list((out / 'runs').glob('*.json'))) < 2:
            assert p.poll() is None, p.stdout.read()
            assert time.monotonic() < deadline, 'no 2 runs within 120 s'
            time.sleep(0.05)
        p.send_signal(signal.SIGTERM)
        text = p.communicate(timeout=60)[0]
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == sweep.EXIT_INTERRUPTED, text
    assert 'run the same command again' in text
    done = len(list((out / 'runs').glob('*.json')))
    assert 2 <= done < 12, f'{done} runs cached: the interrupt came too late to test resuming'
    assert sweep.main(argv + ['--quiet']) == 0
    rep = json.loads((out / 'report.json').read_text())
    assert (rep['cached'], rep['computed']) == (done, 12 - done)
    assert len(pd.read_parquet(out / 'sweep.parquet')) == 12
    # and a third time nothing is computed; --no-compute reads the cache only
    assert sweep.main(argv + ['--quiet']) == 0
    more = [a.replace('2.5,3', '2.5,3,3.5') for a in argv]
    assert sweep.main(more + ['--quiet', '--no-compute']) == 0
    assert len(pd.read_parquet(out / 'sweep.parquet')) == 12
    assert sweep.main(argv + ['--quiet']) == 0
    rep = json.loads((out / 'report.json').read_text())
    assert (rep['cached'], rep['computed']) == (12, 0)


@pytest.mark.parametrize('args, words', [
    (['--grid', 'trajectory.speed_scal=1,2'], ['--grid trajectory.speed_scal=1', 'unknown key(s) speed_scal']),
    (['--grid', 'trajectory.speed=1,-1'], ['--grid trajectory.speed=-1', 'must be > 0']),
    (['--grid', 'trajectory.speed=1,2'], ['--grid trajectory.speed=2', 'too aggressive', 'trajectory.feasibility']),
    (['--grid', 'speed_scale'], ['expected KEY=']),
    (['--grid', 'trajectory.speed='], ['no values']),
    (['--sample', 'disturbances.scale=uniform(3,1)', '--samples', '4'], ['disturbances.scale', 'a < b']),
    (['--sample', 'disturbances.scale=uniform(0,-1)', '--samples', '4'], ['a < b']),
    (['--sample', 'disturbances.scale=uniform(-2,1)', '--samples', '4'], ['disturbances.scale', 'must be >= 0']),
    (['--sample', 'disturbances.scale=loguniform(0,1)', '--samples', '4'], ['loguniform', '0 < a']),
    (['--sample', 'disturbances.scale=normal(0,1)', '--samples', '4'], ['uniform(a,b), loguniform(a,b) or choice']),
    (['--sample', 'disturbances.scale=uniform(0,1)'], ['--sample needs --samples']),
    (['--seeds', '3'], ['--seeds 3', 'nothing in these runs is random']),
    (['--grid', 'controller.cbf.enabled=true,false'], ['--cbf on|off|both']),
    (['--grid', 'disturbances.scale=1,2', '--grid', 'disturbances.scale=3'], ['swept twice']),
    (['--cbf', 'maybe'], ['--cbf', 'on, off or both']),
    (['--workers', '0'], ['--workers 0']),
])
def test_bad_options_get_a_named_error_before_anything_starts(tmp_path, capsys, args, words):
    out = tmp_path / 'sw'
    assert sweep.main(['--config', str(PAPER), '--duration', '1', '--out', str(out), *args]) == sweep.EXIT_CONFIG
    err = capsys.readouterr().err
    for w in words:
        assert w in err, err
    assert not out.exists()


def test_plan_of_grid_samples_and_seeds():
    plan = make_plan(PAPER, ['trajectory.speed=0.5,1'], ['disturbances.scale=uniform(0,2)',
                     'mismatch.payload_mass=choice(0.0,0.2)'], samples=3, seeds=2, cbf='both', duration=1.0,
                     sets={'disturbances': {'profile': 'random'}})
    assert len(plan.runs) == 2 * 3 * 2 * 2
    assert plan.keys == ['trajectory.speed', 'disturbances.scale', 'mismatch.payload_mass']
    scales = {r.values['disturbances.scale'] for r in plan.runs}
    assert len(scales) == 3 and all(0.0 <= s <= 2.0 for s in scales)
    # the run seed reaches the random parts (mismatch only where a fraction is non-zero)
    for r in plan.runs:
        assert r.overrides['disturbances']['seed'] == r.seed
        assert ('seed' in r.overrides.get('mismatch', {})) == (r.values['mismatch.payload_mass'] > 0)
    # the same options give the same plan (resume), another sample seed other points
    again = make_plan(PAPER, ['trajectory.speed=0.5,1'], ['disturbances.scale=uniform(0,2)',
                      'mismatch.payload_mass=choice(0.0,0.2)'], samples=3, seeds=2, cbf='both', duration=1.0,
                      sets={'disturbances': {'profile': 'random'}})
    assert [r.key for r in again.runs] == [r.key for r in plan.runs]
    other = make_plan(PAPER, [], ['disturbances.scale=uniform(0,2)'], samples=3, duration=1.0, sample_seed=1)
    first = make_plan(PAPER, [], ['disturbances.scale=uniform(0,2)'], samples=3, duration=1.0)
    assert {r.values['disturbances.scale'] for r in other.runs} != {r.values['disturbances.scale'] for r in first.runs}
    # the key follows every resolved value: a changed default-valued key changes it
    k1 = make_plan(PAPER, [], cbf='on', duration=1.0).runs[0].key
    k2 = make_plan(PAPER, [], cbf='on', duration=1.0, sets={'controller': {'cbf': {'alpha': 6.5}}}).runs[0].key
    assert k1 != k2
    # short runs take their errors over the whole run
    assert plan.window_start == 0.0 and plan.notes


def test_verdict_by_the_outcome_thresholds_and_flat_metrics():
    """One set of thresholds (the scenario's ``outcome`` section) decides every flag, each just
    inside and just outside its limit."""
    m = {'diverged': False, 'min_h': -0.0005, 'min_D': 0.2, 'position_max': 0.1, 'end_time': 20.0,
         'covered_time': 20.0, 'min_h_per_cable': [0.1, -0.0005, 0.2], 'min_D_per_pair': {'1-2': 0.3, '1-3': 0.2, '2-3': 0.4}}
    oc = {'lost_barrier': -0.9, 'lost_error': 1.0, 'cone_tolerance': 1e-3, 'tracking_error': 0.3}
    v = verdict(m, oc)
    assert {k: v[k] for k in ('completed', 'lost', 'cone_kept', 'apart', 'tracked', 'success')} == {
        'completed': True, 'lost': False, 'cone_kept': True, 'apart': True, 'tracked': True, 'success': True}
    assert v['outcome'] == 'ran 20.0 s'
    eps = 1e-9
    assert verdict({**m, 'min_h': -1e-3 + eps}, oc)['cone_kept'] and not verdict({**m, 'min_h': -1e-3 - eps}, oc)['cone_kept']
    assert verdict({**m, 'min_D': eps}, oc)['apart'] and not verdict({**m, 'min_D': 0.0}, oc)['apart']
    assert verdict({**m, 'position_max': 0.3}, oc)['tracked'] and not verdict({**m, 'position_max': 0.3 + eps}, oc)['tracked']
    assert not verdict({**m, 'position_max': float('nan')}, oc)['tracked']
    assert not verdict({**m, 'min_h': -0.9 + eps}, oc)['lost'] and verdict({**m, 'min_h': -0.9 - eps}, oc)['lost']
    assert not verdict({**m, 'position_max': 1.0}, oc)['lost'] and verdict({**m, 'position_max': 1.0 + eps}, oc)['lost']
    assert verdict({**m, 'diverged': True}, oc)['lost'] and not verdict({**m, 'diverged': True}, oc)['success']
    # another threshold moves the flag with it
    assert verdict({**m, 'position_max': 0.5}, {**oc, 'tracking_error': 0.6})['tracked']
    lost = verdict({**m, 'min_h': -1.5, 'first_fallen_time': 0.31}, oc)
    assert lost['lost'] and lost['lost_time'] == 0.31 and lost['outcome'].startswith('lost at 0.31 s')
    f = flat_metrics(m)
    assert f['min_h_2'] == -0.0005 and f['min_D_1-3'] == 0.2 and 'min_D_per_pair' not in f
    assert is_timing('qp_time_p99_us') and is_timing('wall_time_s') and not is_timing('min_D')


def test_sweep_error_is_a_config_error_naming_the_option():
    from cbf_transport_common.validation import ConfigError
    with pytest.raises(ConfigError) as e:
        make_plan(PAPER, ['run.duration=0'])
    assert isinstance(e.value, SweepError) and '--grid run.duration=0' in str(e.value)
