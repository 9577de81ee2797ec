"""``cbf_launch``: start the node graph of one scenario file, run it, record it, stop it.

Each node is its own OS process with its own parameter file (written from the checked config
into the output folder): the recorder first, then one UAV node per vehicle (namespace
``/uav<i>``), the allocator, and last the plant (the simulator, or another node honouring
docs/bridge_contract.md named in ``launch.plant``); with ``launch.visualizer`` (``--viz``) the
visualiser right after the recorder (its ``/viz/*`` topics are recorded). The plant starts
stepping only once every subscriber is matched, so no message of a lockstep run is lost to
discovery.

While running, node logs are streamed with a ``[node]`` prefix (``--quiet``: warnings and errors
only) and a progress line shows plant time / end time and the real-time factor. The run ends
when the plant reports the end of the scenario; then the nodes are stopped with SIGINT in
reverse order, the recorder last so the bag holds everything. Ctrl-C does the same. If any
node dies, the launcher says which and with what status, stops the rest (the recorder closes
the bag with everything up to then) and exits 1. A bad config file stops the launch before any
node starts (exit 2).

Faults: ``faults.kill`` / ``--kill-at uav2:8.0`` makes that node SIGKILL itself at its first input
stamped 8 s or later (``graph.kill_at``: a crash at a reproducible step, so a lockstep run loses
it at the same plant time on every machine); the run goes on, and that node's topics are left
out of the published-vs-recorded check (its counts died with it). When the plant reports that fewer than 3 UAVs are left, the payload's
attitude is uncontrollable: the launcher says so, lets the fail-safe run for 0.5 s of plant
time (so the bag shows it) and ends the run with exit 1.

Several hosts: ``Launcher(host_for=...)`` (or ``--hosts FILE``, a JSON object
``{node: {"prefix": [...], "env": {...}}}``) runs each node behind a command prefix (e.g.
``ip netns exec <ns>``) with extra environment (e.g. ``ROS_STATIC_PEERS``).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from pathlib import Path

from cbf_transport_common import topics
from cbf_transport_common.domain import local_discovery, reserve_domain_id
from cbf_transport_common.lifetime import InjectedCrash
from cbf_transport_common.outputs import prepare_output
from cbf_transport_common.paramfile import write_params_file
from cbf_transport_common.validation import ConfigError
from cbf_transport_msgs.msg import PlantStatus
from cbf_transport_scenario.options import add_run_options, build_overrides, default_config, duration_arg
from cbf_transport_scenario.rules import PREFLIGHT_SKIP
from cbf_transport_scenario.scenario_file import ScenarioConfig, load_config

from . import preflight
from .processes import RT_NICE, ManagedNode, _say, describe_exit, find_executable, program, raised_priority_allowed
from .report import check_counts, expected_wall, graph_key, pace_report, remember_pace

EXIT_OK, EXIT_FAILED, EXIT_CONFIG, EXIT_INTERRUPTED = 0, 1, 2, 130


class Launcher:
    def __init__(self, cfg: ScenarioConfig, out_dir: Path, *, bag_path: Path | None = None,
                 quiet: bool = False, progress_interval: float = 2.0, host_for=None,
                 realtime_priority: bool | None = None, keep_pace: bool = True, own_domain: bool = False):
        self.cfg = cfg
        # a domain reserved for this run even when ROS_DOMAIN_ID is set (a preflight, a run of a
        # batch: nothing else of the user's domain may hear it or be heard)
        self.own_domain = own_domain
        self.keep_pace = keep_pace      # a lockstep run's pace is this graph's next estimate
        # the control loop's scheduling class: as launch.priority says for a real-time run
        if realtime_priority is None:
            realtime_priority = cfg['simulator'].mode == 'realtime'
        self.realtime_priority = realtime_priority and cfg.launch.priority == 'auto'
        self.out = Path(out_dir)
        self.bag_path = bag_path or self.out / 'bag'
        self.quiet = quiet
        self.progress_interval = progress_interval
        self.nodes: list[ManagedNode] = []
        self.status = None          # last /plant/status
        self.status_rx: float | None = None   # when it came (steady clock)
        self.cpu: dict | None = None    # steptimes.pace of the run (also <out>/cpu.json)
        self.rtf: float | None = None   # plant seconds per wall second (the plant's own marks)
        self.interrupted = False
        self.failure: str | None = None
        # host_for(node name) -> (command prefix, extra environment), e.g. a network namespace
        self.host_for = host_for
        # faults.kill: the node SIGKILLs itself at its first input stamped >= t (graph.kill_at)
        self.kills = dict(cfg['faults'].kill)
        self.killed: set[str] = set()
        self.too_few_since: float | None = None
        self.too_few_left = 0
        self.zygote = None

    def kill_at(self, name: str) -> float:
        """The plant time at which node ``name`` crashes on purpose (``faults.kill``; -1: never)."""
        return float(self.kills.get(name, -1.0))

    def _injected(self, nd: ManagedNode) -> bool:
        """Whether ``nd`` died of its injected crash (SIGKILL after printing the mark)."""
        return (nd.name in self.kills and nd.proc.returncode == -signal.SIGKILL
                and any(InjectedCrash.MARK in line for line in nd.lines))

    # -- building the graph ---------------------------------------------------------------------
    def _plan(self) -> None:
        cfg, out, n = self.cfg, self.out, self.cfg.system.n
        counts = str(out / 'counts')
        params = out / 'params'
        ln = cfg.launch

        def ros_args(name: str, ns: str, file: Path) -> list[str]:
            args = ['--ros-args', '-r', f'__node:={name}']
            if ns:
                args += ['-r', f'__ns:={ns}']
            # every node runs on its own steady/system clock: the controllers are driven by the
            # stamps of their inputs, not by /clock (which is for tools and bag replay), and the
            # /clock deliveries to 4+ controllers per step would cost a fifth of the step
            return args + ['--params-file', str(file), '-p', 'use_sim_time:=false']

        rt = {}
        if self.realtime_priority:
            if raised_priority_allowed():
                rt = {k: ['nice', '-n', str(v)] for k, v in RT_NICE.items()}
                _say(f'real time: the plant runs at nice {RT_NICE["simulator"]}, the allocator and the UAV '
                     f'nodes at {RT_NICE["uav"]}, the recorder at +10 (launch.priority: auto)')
            else:
                _say('WARNING: this machine does not allow raising a process\'s priority (nice -n -1): '
                     'the control loop runs at normal priority and competes with everything else; '
                     'run as a user with CAP_SYS_NICE (or set launch.priority: off to silence this)')
        viz = ln.visualizer
        if cfg.run.record:
            rec = {'bag_path': str(self.bag_path), 'storage': cfg.run.storage,
                   'flush_interval': float(cfg.run.flush_interval), 'num_uavs': n,
                   'command_layout': ln.command_layout,
                   'scenario': json.dumps(cfg.resolved()), 'counts_dir': counts}
            extra = {**(topics.viz_topics() if viz else {}),
                     **(topics.measurement_topics(n) if cfg['sensors'].enabled else {})}
            if extra:
                rec['extra_topics'] = [f'{t}:{m}' for t, m in extra.items()]
            f = write_params_file(params / 'recorder.yaml', '/recorder', rec)
            self.nodes.append(ManagedNode('recorder', [find_executable('cbf_transport_recording', 'recorder_node'),
                                                       *ros_args('recorder', '', f)], out / 'logs' / 'recorder.log'))
        if viz:      # before the plant, so it is subscribed by the first frames
            f = write_params_file(params / 'visualizer.yaml', '/visualizer',
                                  cfg.node_params('visualizer', counts_dir=counts))
            self.nodes.append(ManagedNode('visualizer', [find_executable('cbf_transport_viz', 'visualizer_node'),
                                                         *ros_args('visualizer', '', f)], out / 'logs' / 'visualizer.log'))
        exe = program(ln.uav)
        for i in range(1, n + 1):
            p = cfg.node_params('uav', counts_dir=counts, kill_at=self.kill_at(f'uav{i}'))
            p['uav'] = {'index': i}
            f = write_params_file(params / f'uav{i}.yaml', f'/uav{i}/uav_controller', p)
            self.nodes.append(ManagedNode(f'uav{i}', [*rt.get('uav', []), *exe,
                                                      *ros_args('uav_controller', f'/uav{i}', f)],
                                          out / 'logs' / f'uav{i}.log'))
        if cfg['sensors'].enabled:     # the controllers read the estimator's team state, not the plant's
            f = write_params_file(params / 'estimator.yaml', '/estimator',
                                  cfg.node_params('estimator', counts_dir=counts, kill_at=self.kill_at('estimator')))
            self.nodes.append(ManagedNode('estimator', [*rt.get('allocator', []),
                                                        find_executable('cbf_transport_estimation', 'estimator_node'),
                                                        *ros_args('estimator', '', f)], out / 'logs' / 'estimator.log'))
        f = write_params_file(params / 'allocator.yaml', '/allocator',
                              cfg.node_params('allocator', counts_dir=counts, kill_at=self.kill_at('allocator')))
        self.nodes.append(ManagedNode('allocator', [*rt.get('allocator', []), *program(ln.allocator),
                                                    *ros_args('allocator', '', f)],
                                      out / 'logs' / 'allocator.log'))
        f = write_params_file(params / 'simulator.yaml', '/simulator',
                              cfg.node_params('plant', counts_dir=counts, kill_at=self.kill_at('simulator')))
        self.nodes.append(ManagedNode('simulator', [*rt.get('simulator', []), *program(ln.plant),
                                                    *ros_args('simulator', '', f)],
                                      out / 'logs' / 'simulator.log'))

    # -- running --------------------------------------------------------------------------------
    def run(self) -> int:
        if self.cfg.run.record and self.bag_path.exists():
            raise ConfigError(f'the bag {self.bag_path} exists already: pass another --out or --bag, '
                              'or remove it (nothing was started)')
        (self.out / 'logs').mkdir(parents=True, exist_ok=True)
        for note in self.cfg.notes:
            _say(note)
        if self.cfg['simulator'].mode == 'realtime' and self.cfg.launch.preflight == 'auto':
            rate = self.cfg['simulator'].control_rate
            _say(f'preflight: can this machine hold {rate:g} Hz in real time? A {self.cfg.launch.preflight_duration:g} s '
                 'lockstep run of the same graph measures it')
            tries, best = self.cfg.launch.preflight_tries, None
            for k in range(tries):
                pace = preflight_pace(self.cfg, self.out / ('preflight' if k == 0 else f'preflight_{k + 1}'),
                                      quiet=True)
                if pace == EXIT_INTERRUPTED:        # Ctrl-C / SIGTERM during the measurement: stop here
                    self.interrupted = True
                    self.failure = 'interrupted during the preflight'
                    return EXIT_INTERRUPTED
                if pace is not None:
                    best = pace if best is None else max(best, pace)
                v = preflight.decide(rate, best, self.cfg.launch.preflight_margin)
                if v.ok or k == tries - 1:
                    break
                got = 'no pace' if pace is None else f'{pace:.0f} steps/s'
                _say(f'preflight: measured {got}, less than the {self.cfg.launch.preflight_margin * rate:.0f} '
                     'needed: measuring again '
                     f'({k + 2} of {tries}; a start-up or a passing load can slow one run)')
            _say(f'preflight: {v.text()}')
            if not v.ok:
                self.failure = f'preflight: {v.text()}'
                _say(f'FAILED: {self.failure}')
                return EXIT_FAILED
        self._plan()
        sim = self.cfg['simulator']
        key = graph_key(self.cfg.system.n, self.cfg.run.record, self.cfg['sensors'].enabled, self.cfg.launch.visualizer)
        steps = int(round(self.cfg.run.duration * sim.control_rate))
        if sim.mode == 'lockstep':
            _say(f'lockstep at {sim.control_rate:g} Hz for {self.cfg.run.duration:g} s: {expected_wall(key, steps)}')
        env_for_id = {k: v for k, v in os.environ.items() if not (self.own_domain and k == 'ROS_DOMAIN_ID')}
        with reserve_domain_id(env_for_id) as dom:
            env = local_discovery(dict(os.environ, ROS_DOMAIN_ID=str(dom.domain_id), PYTHONUNBUFFERED='1',
                                       RCUTILS_COLORIZED_OUTPUT='0'))
            _say(f'ROS_DOMAIN_ID={dom.domain_id} ROS_AUTOMATIC_DISCOVERY_RANGE='
                 f'{env["ROS_AUTOMATIC_DISCOVERY_RANGE"]}; output in {self.out}')
            # launch.start: fork -- one process imports every node's modules while this one sets up
            self.zygote = self._start_zygote(env)
            import rclpy
            ctx = rclpy.Context()
            rclpy.init(context=ctx, domain_id=dom.domain_id)
            node = rclpy.create_node('launcher', context=ctx)
            from rclpy.executors import SingleThreadedExecutor

            from cbf_transport_common.ros import qos
            node.create_subscription(PlantStatus, topics.PLANT_STATUS,
                                     self._on_status, qos(topics.STATUS))
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node)
            old = signal.signal(signal.SIGINT, self._on_sigint)
            old_term = signal.signal(signal.SIGTERM, self._on_sigint)
            try:
                code = self._run_graph(env, ex, node)
            finally:
                signal.signal(signal.SIGINT, old)
                signal.signal(signal.SIGTERM, old_term)
                self._shutdown()
                if self.zygote is not None:
                    self.zygote.close()
                ex.shutdown()
                node.destroy_node()
                rclpy.try_shutdown(context=ctx)
        return self._report(code)

    def _start_zygote(self, env: dict):
        """The zygote that forks the nodes (``launch.start: fork``; None: every node is exec'd)."""
        if self.cfg.launch.start != 'fork' or self.host_for is not None:
            return None
        from .zygote import Zygote, python_script
        progs = list(dict.fromkeys(c[3] if c[:2] == ['nice', '-n'] else c[0] for c in (nd.cmd for nd in self.nodes)))
        progs = [p for p in progs if python_script(p)]
        return Zygote(progs, env) if progs else None

    def _on_status(self, m) -> None:
        self.status = m
        self.status_rx = time.monotonic()

    def _on_sigint(self, signum, _frame):
        if not self.interrupted:
            _say(f'{signal.Signals(signum).name}: stopping every node')
        self.interrupted = True

    def _dead(self) -> ManagedNode | None:
        for nd in self.nodes:
            if nd.proc is not None and not nd.alive() and not nd.expected_exit:
                if self._injected(nd):
                    nd.expected_exit = True
                    self.killed.add(nd.name)
                    _say(f'fault at plant t = {self.kill_at(nd.name):.3f} s: {nd.name} SIGKILLed itself '
                         '(faults.kill); the run goes on without it')
                    continue
                return nd
        return None

    def _run_graph(self, env, ex, node) -> int:
        t_start = time.monotonic()
        for nd in self.nodes:
            if self.host_for is not None:
                prefix, extra = self.host_for(nd.name)
                nd.cmd = [*prefix, *nd.cmd]
                nd.start(dict(env, **extra), self.quiet)
            else:
                nd.start(env, self.quiet, self.zygote)
            prog = nd.cmd[3] if nd.cmd[:2] == ['nice', '-n'] else nd.cmd[0]
            how = 'forked' if getattr(nd.proc, 'forked', False) else 'exec'
            _say(f'started {nd.name} (pid {nd.proc.pid}, {how}): {prog}')
        # all at once: no publisher sends its first message before the recorder's subscription
        # is matched too (graph.expected_subscribers), so the recorder needs no head start
        names = {('simulator', '/'), ('allocator', '/')} | ({('recorder', '/')} if self.cfg.run.record else set()) | {
            ('uav_controller', f'/uav{i}') for i in range(1, self.cfg.system.n + 1)}
        if self.cfg.launch.visualizer:
            names.add(('visualizer', '/'))
        if self.cfg['sensors'].enabled:
            names.add(('estimator', '/'))
        if not self._wait(ex, lambda: names <= set(node.get_node_names_and_namespaces()) or self._dead(),
                          self.cfg.run.discovery_timeout, 'every node to appear'):
            return EXIT_INTERRUPTED if self.interrupted else EXIT_FAILED
        _say(f'all {len(self.nodes)} nodes are up after {time.monotonic() - t_start:.1f} s; '
             'the plant starts once every subscription is matched')
        duration = self.cfg.run.duration
        t_run = None
        t0 = 0.0                    # plant time when t_run was taken (progress line)
        last_print = 0.0
        while True:
            ex.spin_once(timeout_sec=0.05)
            dead = self._dead()
            if dead is not None:
                self.failure = (f'node {dead.name} died ({describe_exit(dead.proc.returncode)}) at plant '
                                f't = {self._t():.3f} s; its last lines:\n' + ''.join(dead.lines[-10:]))
                return EXIT_FAILED
            if self.interrupted:
                return EXIT_INTERRUPTED
            if self._plant_silent(t_start):
                return EXIT_FAILED
            st = self.status
            if st is not None:
                left = self.cfg.system.n - len(st.stopped_uavs)
                if left < 3 and self.too_few_since is None:
                    self.too_few_since, self.too_few_left = self._t(), left
                    _say(f'ERROR: only {left} UAV(s) left (stopped: {list(st.stopped_uavs)}): the payload '
                         'attitude is uncontrollable with fewer than 3 cables; the allocator fails safe '
                         '(SPLIT_DEGRADED: the remaining UAVs hold the payload weight); ending the run')
                if self.too_few_since is not None and self._t() >= self.too_few_since + 0.5:
                    self.failure = (f'only {self.too_few_left} UAV(s) left at t = {self.too_few_since:.3f} s: the attitude '
                                    'is uncontrollable; the run was ended after 0.5 s of fail-safe hold')
                    return EXIT_FAILED
            if st is not None and t_run is None and st.steps > 0:
                t_run, t0 = time.monotonic(), self._t()
            now = time.monotonic()
            if st is not None and now - last_print >= self.progress_interval:
                last_print = now
                rtf = (self._t() - t0) / (now - t_run) if t_run and now > t_run else 0.0
                _say(f'progress: t = {self._t():7.2f} / {duration:.2f} s   real-time factor '
                     f'{rtf:5.2f}x   slack steps {st.slack_steps}   rejected {st.rejected_commands}')
            if st is not None and st.state == PlantStatus.STATE_ALL_LOST:
                self.failure = st.message
                return EXIT_FAILED
            if st is not None and st.state in (PlantStatus.STATE_FINISHED, PlantStatus.STATE_FAILED):
                self.wall = now - (t_run or now)
                what = 'finished' if st.state == PlantStatus.STATE_FINISHED else 'stopped stepping'
                _say(f'the plant {what} at t = {self._t():.3f} s ({st.steps} steps)'
                     + (f'; {st.message}' if st.message else ''))
                return EXIT_OK

    def _plant_silent(self, t_start: float) -> bool:
        """No /plant/status for longer than the plant may legitimately be quiet (start-up
        discovery, a lockstep step waiting on a lost UAV): fail instead of waiting forever."""
        f = self.cfg['faults']
        limit = 2.0 * (self.cfg.run.discovery_timeout + f.lockstep_timeout + f.peer_timeout)
        since = self.status_rx if self.status_rx is not None else t_start
        if time.monotonic() - since <= limit:
            return False
        self.failure = (f'no /plant/status for {limit:g} s ({"none ever" if self.status is None else "last at plant t = %.3f s" % self._t()}): '
                        'the plant is silent or its status does not reach the launcher; see logs/simulator.log')
        return True

    def _t(self) -> float:
        st = self.status
        return 0.0 if st is None else st.header.stamp.sec + st.header.stamp.nanosec * 1e-9

    def _wait(self, ex, pred, timeout, what) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.interrupted:
                return False
            dead = self._dead()
            if dead is not None:
                self.failure = (f'node {dead.name} died at start-up ({describe_exit(dead.proc.returncode)}); '
                                f'its last lines:\n' + ''.join(dead.lines[-15:]))
                return False
            if pred():
                return True
            ex.spin_once(timeout_sec=0.05)
        self.failure = f'timed out after {timeout:g} s waiting for {what}'
        return False

    def _shutdown(self) -> None:
        """SIGINT to the controllers, then the plant, the recorder last (it drains what is still
        in flight before it closes the bag); SIGKILL what does not exit in time. The plant goes
        after the controllers so its last publication (the "finished" status the launcher
        reacts to) is complete before it is told to stop. The nodes of one rank are stopped
        together (each takes about a second to shut down; one after the other, five took five)."""
        timeout = self.cfg.launch.shutdown_timeout
        rank = {'simulator': 1, 'visualizer': 2, 'recorder': 3}
        for r in sorted({rank.get(nd.name, 0) for nd in self.nodes}):
            group = [nd for nd in self.nodes if rank.get(nd.name, 0) == r]
            for nd in group:
                nd.expected_exit = True
                nd.signal(signal.SIGINT)
            deadline = time.monotonic() + timeout
            for nd in group:
                if nd.proc is not None and nd.wait(max(0.0, deadline - time.monotonic())) is None:
                    _say(f'{nd.name} did not exit {timeout:g} s after SIGINT: killing it')
                    nd.signal(signal.SIGKILL)
                    nd.wait(timeout)
            for nd in group:
                if nd.proc is not None:
                    nd.finish()

    # -- the end --------------------------------------------------------------------------------
    def _report(self, code: int) -> int:
        p = pace_report(self.out)
        if p is not None:
            self.rtf, self.cpu = p['rtf'], p
            sim = self.cfg['simulator']
            if self.keep_pace and code == EXIT_OK and sim.mode == 'lockstep' and p['steps'] >= 100:
                remember_pace(graph_key(self.cfg.system.n, self.cfg.run.record, self.cfg['sensors'].enabled,
                                        self.cfg.launch.visualizer), p['rtf'] * sim.control_rate)
        for nd in self.nodes:
            if nd.proc is None:
                continue
            rc = nd.proc.returncode
            ok = rc in (0, -signal.SIGINT, 130)
            if not ok or code != EXIT_OK:
                _say(f'  {nd.name:<10} {describe_exit(rc)}')
        if self.failure:
            _say(f'FAILED: {self.failure}')
        if self.cfg.run.record and (code == EXIT_OK or self.too_few_since is not None):
            lost = set(self.status.stopped_uavs) if self.status is not None else set()
            if not check_counts(self.out, self.bag_path, self.killed, lost):
                code = EXIT_FAILED
        if self.cfg.run.record and (self.bag_path.exists()):
            _say(f'bag: {self.bag_path}')
        return code

def preflight_pace(cfg, out: Path, quiet: bool = True) -> float | None:
    """Run the graph of ``cfg`` in lockstep for ``launch.preflight_duration`` plant seconds, with
    the scheduling priority of the real-time run; returns its pace [steps/s] (None: it failed;
    ``EXIT_INTERRUPTED``: a signal stopped it); ``preflight.decide`` judges it."""
    from cbf_transport_common.paramfile import merge
    over = {'simulator': {'mode': 'lockstep'}, 'run': {'duration': cfg.launch.preflight_duration},
            'faults': {'kill': [], 'link_delay': 0.0, 'link_drop': 0.0}, 'launch': {'preflight': 'off'}}
    check = load_config(cfg.path, merge(cfg.data, over))     # cfg.data: file + overrides
    launch = Launcher(check, out, quiet=quiet, progress_interval=1e9, realtime_priority=True, own_domain=True)
    code = launch.run()
    if code == EXIT_INTERRUPTED:
        return EXIT_INTERRUPTED
    if code != 0:
        return None
    from cbf_transport_common.steptimes import load_timing, pace
    p = pace(load_timing(out / 'counts'), skip_s=PREFLIGHT_SKIP * cfg.launch.preflight_duration)
    return None if p['rtf'] is None else p['rtf'] * cfg['simulator'].control_rate


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_launch', description=__doc__.split('\n\n')[0])
    add_run_options(ap)
    ap.add_argument('--bag', type=Path, help='bag folder (default: OUT/bag)')
    ap.add_argument('--out', type=Path, help='output folder (default: out/run-<time>)')
    ap.add_argument('--no-record', action='store_true', help='run without the recorder')
    ap.add_argument('--quiet', action='store_true', help='stream only warnings and errors of the nodes')
    ap.add_argument('--viz', action='store_true', help='start the visualiser: the 3D scene on '
                                                      '/viz/markers, recorded with the run')
    ap.add_argument('--kill-at', action='append', default=[], metavar='NODE:T',
                    help='SIGKILL NODE (uav2, allocator, ...) at plant time T s (repeatable; adds '
                         'to faults.kill)')
    ap.add_argument('--hosts', type=Path, help='JSON {node: {"prefix": [...], "env": {...}}}: run '
                                               'each node behind a prefix (e.g. ip netns exec NS)')
    ap.add_argument('--progress-interval', type=duration_arg, default=2.0, metavar='S',
                    help='wall seconds between progress lines (default 2)')
    a = ap.parse_args(argv)
    try:
        ov = build_overrides(a)
        if a.kill_at:
            from cbf_transport_scenario.scenario_file import load_yaml
            base = load_yaml(a.config or default_config()).get('faults', {}) or {}
            kills = list(ov.get('faults', {}).get('kill', base.get('kill', []) or []))
            ov.setdefault('faults', {})['kill'] = kills + list(a.kill_at)
        cfg = load_config(a.config or default_config(), ov)
    except ConfigError as exc:
        print(f'[launch] config error: {exc}', file=sys.stderr)
        return EXIT_CONFIG
    for w in getattr(cfg, 'warnings', []):
        _say(f'WARNING: {w}')
    out = prepare_output(a.out or Path('out') / time.strftime('run-%Y%m%d-%H%M%S'))
    try:
        host_for = None
        if a.hosts:
            table = json.loads(a.hosts.read_text())
            host_for = lambda name: (list(table.get(name, {}).get('prefix', [])),  # noqa: E731
                                     dict(table.get(name, {}).get('env', {})))
        return Launcher(cfg, out, bag_path=a.bag, quiet=a.quiet, host_for=host_for,
                        progress_interval=a.progress_interval).run()
    except ConfigError as exc:
        print(f'[launch] config error: {exc}', file=sys.stderr)
        return EXIT_CONFIG


if __name__ == '__main__':
    sys.exit(main())
