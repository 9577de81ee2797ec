"""The docs are a contract: every command they show runs as written, in a fresh clone, and says
what the docs say it says (README.md, docs/*.md, the packages' READMEs; docs/results/ holds dated
records of measurements and is not run).

A clone of this repository's HEAD is set up from nothing but the clone (``ros2_ws/setup.sh``: its
own build, install and compiled kernels; the pinned dependencies from the venv of this checkout,
``CBF_VENV``, which holds no command of the workspace); then every block of every doc runs in
its own ``bash``, in reading order, from the clone's root, with ``CBF_MAX_DURATION`` set (the one
documented way to make every run short). A block fails the test when a command exits non-zero,
or when the output the doc shows for it is not in what it printed. The main job is checked
further: ``ros2_ws/cbf paper`` ends with the folder it names holding both bags, the figures, the
metrics and the animation, the run with the CBF inside its cones and the one without leaving them.

The blocks run in ``LANES`` lanes at once (threads, each starting one block's ``bash`` at a time),
the rest of the suite beside them. Blocks that share a folder under ``out/`` (one reads what the
other wrote) or a command line (a later doc repeating an earlier one's, which is not run twice)
form one group, run in reading order by one lane; the longest groups are started first.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import machine
import pytest
from doccmds import SKIP_MARK, blocks, output_matches

ROOT = Path(__file__).resolve().parents[2]
SHORT = '3'          # CBF_MAX_DURATION of every run [plant s]
DOCS = ['README.md', *sorted(str(p.relative_to(ROOT)) for p in (ROOT / 'docs').glob('*.md')),
        *sorted(str(p.relative_to(ROOT)) for p in (ROOT / 'src').glob('*/README.md'))]

# the docs' commands take about twenty minutes on this machine: more than the suite's 600 s a test
pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(3600)]
# the module holds the machine command by command (tests/machine.py): a command with real-time
# runs has it alone (under load one could be refused or lose a UAV), the others share it with the
# rest of the suite (a benchmark's figures, which the docs mark machine-dependent, are not checked)
HOLDS_THE_MACHINE_ITSELF = True
REALTIME = re.compile(r'--realtime|cbf_link_faults|ros2_ws/cbf bench')
# a line that leaves state to the next (a variable, a folder, a background job): such a block
# runs as one script, holding the machine for all of it
STATEFUL = re.compile(r'^(export|cd|wait|set|source|\.)\b|^[A-Za-z_]\w*=\S*$|&\s*$')
LANES = 2
# the groups that take longest (a few minutes each on two cores) start first, so that the lanes
# end together: the two plants compared, the fault runs with the real-time link faults, the results matrix
LONGEST_FIRST = ('cbf_compare_plants', 'cbf_link_faults', 'cbf_results')


def _user_env(clone: Path) -> dict:
    """A fresh login's environment: no workspace sourced, no venv active, no domain chosen."""
    keep = ('HOME', 'USER', 'LANG', 'LC_ALL', 'TERM', 'TMPDIR', 'SHELL', 'PIP_FIND_LINKS', 'PIP_DEFAULT_TIMEOUT')
    env = {k: os.environ[k] for k in keep if k in os.environ}
    env['PATH'] = os.pathsep.join(p for p in os.environ.get('PATH', '').split(os.pathsep)
                                  if '/ros2_ws/' not in p and '.venv' not in p)
    env['CBF_VENV'] = os.environ.get('CBF_VENV', str(ROOT / 'ros2_ws' / '.venv'))   # as ros2_ws/cbf picks it
    env['CBF_MAX_DURATION'] = SHORT
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    return env


@pytest.fixture(scope='module')
def clone(tmp_path_factory):
    dest = tmp_path_factory.mktemp('fresh') / 'cbf_transport'
    r = subprocess.run(['git', 'clone', '--quiet', '--no-hardlinks', str(ROOT), str(dest)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    head = subprocess.run(['git', '-C', str(ROOT), 'rev-parse', 'HEAD'], capture_output=True, text=True).stdout
    assert subprocess.run(['git', '-C', str(dest), 'rev-parse', 'HEAD'], capture_output=True,
                          text=True).stdout == head
    assert not (dest / 'ros2_ws' / 'install').exists() and not (dest / 'ros2_ws' / 'build').exists()
    with machine.hold(exclusive=False):
        setup = subprocess.run(['bash', 'ros2_ws/setup.sh'], cwd=dest, env=_user_env(dest), capture_output=True,
                               text=True, timeout=1200)
    assert setup.returncode == 0, setup.stderr[-4000:]
    assert 'building the workspace' in setup.stderr and 'compiling' in setup.stderr, setup.stderr[-2000:]
    yield dest
    shutil.rmtree(dest.parent, ignore_errors=True)


TIMES: list = []        # (seconds, first command) of every block run: printed at the end of the module


def run_block(clone: Path, commands: list[str], timeout: float = 900,
              exclusive: bool | None = None) -> subprocess.CompletedProcess:
    """The block's lines in bash, stopping at the first that fails (named on stderr). Lines that
    leave no state to the next (``STATEFUL``) run one script each, each holding the machine as it
    needs (``REALTIME``: alone); otherwise the block is one script. ``exclusive`` overrides."""
    parts = [commands] if any(STATEFUL.search(c) for c in commands) else [[c] for c in commands] or [[]]
    out, err, code = [], [], 0
    for part in parts:
        r = _run_script(clone, part, timeout, any(REALTIME.search(c) for c in part) if exclusive is None else exclusive)
        out.append(r.stdout)
        err.append(r.stderr)
        code = r.returncode
        if code != 0:
            break
    return subprocess.CompletedProcess(commands, code, ''.join(out), ''.join(err))


def _run_script(clone: Path, commands: list[str], timeout: float, exclusive: bool) -> subprocess.CompletedProcess:
    script = 'set -o pipefail\ntrap \'echo "[doc test] FAILED: $BASH_COMMAND" >&2\' ERR\nset -e\n' + '\n'.join(commands) + '\n'
    with machine.hold(exclusive=exclusive, what=commands[0] if commands else ''):
        t0 = time.monotonic()
        try:
            return subprocess.run(['bash', '-c', script], cwd=clone, env=_user_env(clone), capture_output=True,
                                  text=True, timeout=timeout, start_new_session=True)
        finally:
            TIMES.append((time.monotonic() - t0, commands[0] if commands else ''))


@pytest.fixture(scope='module', autouse=True)
def _print_times(request):
    """Where the module's time went (the slowest blocks), on pytest's terminal (from an xdist
    worker through its output to the controller: tests/conftest.py prints it in the summary)."""
    t0 = time.monotonic()
    yield
    lines = [f'[doc test] {len(TIMES)} blocks in {sum(t for t, _ in TIMES):.0f} s (module '
             f'{time.monotonic() - t0:.0f} s with the clone\'s set-up); the slowest:',
             *(f'  {t:6.1f} s  {c[:110]}' for t, c in sorted(TIMES, reverse=True)[:15])]
    if hasattr(request.config, 'workeroutput'):
        request.config.workeroutput['summary_lines'] = lines
        return
    tr = request.config.pluginmanager.getplugin('terminalreporter')
    capman = request.config.pluginmanager.getplugin('capturemanager')
    if tr is None or capman is None:
        return
    with capman.global_and_fixture_disabled():      # a teardown's output is captured otherwise
        for line in lines:
            tr.write_line(line)


_DONE: dict = {}        # a workspace command line, comment stripped -> the output of the passed block it ran in


def _key(command: str) -> str:
    return re.sub(r'\s+#\s.*$', '', command).strip()


def _run_doc_block(clone: Path, commands: list[str]) -> subprocess.CompletedProcess:
    """The block, with the workspace commands that an earlier doc's block already ran as written
    (the same line, in the same clone; e.g. a package README repeating the README) left out: their
    output is that block's. Shell lines (``export``, ``wait``) and background jobs always run."""
    def done(c):
        return c.startswith('ros2_ws/cbf ') and not c.rstrip().endswith('&') and _key(c) in _DONE
    earlier = list(dict.fromkeys(_DONE[_key(c)] for c in commands if done(c)))
    todo = [c for c in commands if not done(c)]
    if todo:
        r = run_block(clone, todo)
    else:
        r = subprocess.CompletedProcess(commands, 0, '', '')
    r = subprocess.CompletedProcess(r.args, r.returncode, ''.join(earlier) + r.stdout, r.stderr)
    if r.returncode == 0:
        for c in todo:
            if c.startswith('ros2_ws/cbf '):
                _DONE.setdefault(_key(c), r.stdout + r.stderr)
    return r


def _groups(items: list) -> list[list]:
    """``items`` ([(doc, block)] in reading order) in groups that must run in order, one after
    the other: blocks that name the same folder under ``out/``, or the same workspace command."""
    parent = list(range(len(items)))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i
    first: dict = {}
    for i, (_, b) in enumerate(items):
        keys = {f'out/{m}' for c in b.commands for m in re.findall(r'\bout/([\w.-]+)', c)}
        keys |= {_key(c) for c in b.commands if c.startswith('ros2_ws/cbf ')}
        for k in keys:
            parent[root(i)] = root(first.setdefault(k, i))
    groups: dict = {}
    for i, item in enumerate(items):
        groups.setdefault(root(i), []).append(item)
    return sorted(groups.values(), key=lambda g: not any(w in c for _, b in g for c in b.commands
                                                         for w in LONGEST_FIRST))


class Lanes:
    """Every block of ``docs``, submitted at once to ``LANES`` threads group by group
    (:func:`_groups`); :meth:`ran` waits for one doc's results."""

    def __init__(self, clone: Path, docs: list[str]):
        self.pool = ThreadPoolExecutor(LANES, thread_name_prefix='doc-lane')
        self.futures: dict = {}             # doc -> [(block, Future or None)]
        self.extra: dict = {}               # test name -> Future of its commands' run (EXTRA)
        items = []
        for doc in docs:
            self.futures[doc] = []
            for b in blocks(clone / doc):
                f = Future() if b.commands else None
                self.futures[doc].append((b, f))
                if f is not None:
                    items.append((f, b))
        for group in _groups(items):
            self.pool.submit(self._run_group, clone, group)

    @staticmethod
    def _run_group(clone: Path, group: list) -> None:
        for f, b in group:
            try:
                f.set_result(_run_doc_block(clone, b.commands))
            except BaseException as exc:        # the test that waits for it says what
                f.set_exception(exc)

    def ran(self, doc: str) -> list:
        """The doc's blocks with what running them gave: [(block, completed process or None)]."""
        return [(b, None if f is None else f.result()) for b, f in self.futures[doc]]

    def close(self) -> None:
        self.pool.shutdown(wait=True)


@pytest.fixture(scope='module')
def lanes(clone, request):
    """The blocks of the docs the selected tests check, running from the start of the module."""
    mine = [it for it in request.session.items if it.module is request.module]
    wanted = {it.callspec.params['doc'] for it in mine if hasattr(it, 'callspec') and 'doc' in it.callspec.params}
    if any(it.originalname == 'test_the_readme_runs_the_main_job_and_every_block_is_run_or_marked'
           or it.originalname == 'test_the_main_job_leaves_bags_figures_metrics_and_the_animation' for it in mine):
        wanted.add('README.md')
    ln = Lanes(clone, [d for d in DOCS if d in wanted])
    # the other tests' commands fill the lanes after the docs' blocks
    names = {it.originalname for it in mine}
    for test, job in EXTRA.items():
        if test in names:
            ln.extra[test] = ln.pool.submit(job, clone)
    yield ln
    ln.close()


def ran(lanes: Lanes, doc: str) -> list:
    return lanes.ran(doc)


@pytest.mark.parametrize('doc', DOCS)
def test_every_command_of_the_doc_runs_as_written(lanes, doc):
    failed = []
    for b, r in ran(lanes, doc):
        if r is None:
            continue
        text = r.stdout + r.stderr
        if r.returncode != 0 and not b.shows_error:
            failed.append(f'{b.where}: exit {r.returncode}: {b.commands}\n{text[-3000:]}')
            continue
        missing = output_matches(b.expected, text)
        if missing is not None:
            failed.append(f'{b.where}: the doc shows "{missing}" but the command printed:\n{text[-3000:]}')
        bad = [ln for ln in text.splitlines() if re.search(r'\[(ERROR|WARN)\]|^WARNING|Traceback', ln)]
        if bad and not any(w in ' '.join(b.commands) for w in (
                'fault', 'printed', 'link_faults', 'compare_plants', 'live_switch', 'cbf_results', 'collision', 'sweep')):
            failed.append(f'{b.where}: a normal run printed errors or warnings: {bad[:5]}')
    assert not failed, '\n\n'.join(failed)


def test_the_readme_runs_the_main_job_and_every_block_is_run_or_marked(lanes):
    readme = ran(lanes, 'README.md')
    cmds = [c for b, _ in readme for c in b.commands]
    assert 'ros2_ws/cbf paper' in ' '.join(cmds)
    skipped = [c for b, _ in readme for c in b.skipped]
    assert all(SKIP_MARK in c for c in skipped) and any('ros2_ws/cbf test' in c for c in skipped)
    assert len(cmds) >= 15, cmds


def test_the_main_job_leaves_bags_figures_metrics_and_the_animation(clone, lanes):
    (b, r), = [(b, r) for b, r in ran(lanes, 'README.md') if any(c.startswith('ros2_ws/cbf paper') for c in b.commands)]
    folder = re.search(r'Everything is in (\S+):', r.stdout)
    assert folder, r.stdout[-2000:]
    out = Path(folder.group(1))
    assert out.is_relative_to(clone / 'out'), out
    for run in ('cbf', 'no_cbf'):
        assert (out / run / 'bag' / 'metadata.yaml').is_file()
    figures = sorted(p.name for p in (out / 'analysis').glob('*.png'))
    assert {'barrier.png', 'cable_angles.png', 'position.png', 'separation_23.png'} <= set(figures), figures
    assert (out / 'flight.gif').stat().st_size > 50_000
    runs = json.loads((out / 'analysis' / 'metrics.json').read_text())['runs']
    with_cbf, without = runs
    assert with_cbf['cbf'] and not without['cbf']
    assert with_cbf['min_h'] >= 0.0 > without['min_h'], (with_cbf['min_h'], without['min_h'])
    # a short run is still long enough (paper.yaml's run.min_duration) to end with the payload on
    # its path: the quick look does not call the CBF's run lost
    assert with_cbf['end_time'] >= float(SHORT) - 0.01
    assert not with_cbf['lost'] and with_cbf['outcome'].startswith('ran'), with_cbf['outcome']
    # the 3D scene was recorded with both runs
    for run in ('cbf', 'no_cbf'):
        assert '/viz/markers' in (out / run / 'bag' / 'metadata.yaml').read_text()


def _help(clone: Path) -> tuple:
    listing = run_block(clone, ['ros2_ws/cbf run'])
    names = re.findall(r'^\s+(cbf_\w+)\s', listing.stdout, re.M)
    # two at a time (each is mostly its imports: about 2.5 s of CPU), each named when it fails
    r = run_block(clone, [f"printf '%s\\n' {' '.join(names)} | xargs -P 2 -I NAME bash -c "
                          "'ros2_ws/cbf run NAME --help > /dev/null || { echo \"NAME --help failed\" >&2; exit 1; }'"],
                  timeout=600, exclusive=False)
    return listing, names, r


def _twice(clone: Path) -> subprocess.CompletedProcess:
    return run_block(clone, ['ros2_ws/cbf run cbf_launch --no-record --duration 0.5 --out out/twice',
                             'ros2_ws/cbf run cbf_launch --duration 0.5 --out out/twice',
                             'ros2_ws/cbf run cbf_launch --duration 0.5 --out out/twice'])


EXTRA = {'test_every_user_command_answers_help': _help, 'test_commands_run_twice_into_the_same_folder': _twice}


def test_every_user_command_answers_help(lanes):
    listing, names, r = lanes.extra['test_every_user_command_answers_help'].result()
    assert listing.returncode == 0, listing.stderr
    assert len(names) >= 18 and 'cbf_paper' in names and 'cbf_launch' in names, listing.stdout
    assert r.returncode == 0, r.stdout + r.stderr
    assert '--help failed' not in r.stderr


def test_a_name_that_exists_nowhere_lists_the_commands(clone):
    r = run_block(clone, ['ros2_ws/cbf run cbf_no_such_command'])
    assert r.returncode == 127
    assert "no command 'cbf_no_such_command'" in r.stderr and 'cbf_launch' in r.stderr and 'cbf_paper' in r.stderr


def test_commands_run_twice_into_the_same_folder(clone, lanes):
    r = lanes.extra['test_commands_run_twice_into_the_same_folder'].result()
    assert r.returncode == 0, r.stderr[-3000:]
    assert (clone / 'out' / 'twice' / 'bag').is_dir() and (clone / 'out' / 'twice.previous' / 'bag').is_dir()
    assert 'moved it to' in r.stderr
    tracked = subprocess.run(['git', 'status', '--porcelain'], cwd=clone, capture_output=True, text=True).stdout
    assert not [ln for ln in tracked.splitlines() if not ln[3:].startswith('out/')], tracked


if __name__ == '__main__':
    sys.exit(pytest.main([__file__, '-v']))
