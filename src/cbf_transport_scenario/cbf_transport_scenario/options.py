"""The command-line options every command that runs a scenario shares (no rclpy): which scenario
file (:func:`default_config`: ``config/paper.yaml`` of the checkout), and the switches that
override it (``--no-cbf``, ``--variant``, ``--start``, ``--duration``, ``--set KEY=VALUE``,
``--plant``, ``--realtime``), turned into the nested overrides :func:`scenario_file.load_config` takes."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from cbf_transport_common.validation import ConfigError

from .scenario_file import parse_set


def build_overrides(a) -> dict:
    ov = parse_set(a.set)
    if a.no_cbf:
        ov.setdefault('controller', {}).setdefault('cbf', {})['enabled'] = False
    if a.variant:
        ov.setdefault('controller', {})['variant'] = a.variant
    if a.start:
        ov.setdefault('trajectory', {})['start'] = a.start
    if a.duration is not None:
        ov.setdefault('run', {})['duration'] = a.duration
    if getattr(a, 'viz', False):
        ov.setdefault('launch', {})['visualizer'] = True
    if getattr(a, 'no_record', False):
        ov.setdefault('run', {})['record'] = False
    if a.realtime:
        ov.setdefault('simulator', {})['mode'] = 'realtime'
    if a.plant:
        if '/' not in a.plant:
            raise ConfigError(f'--plant {a.plant!r}: expected PACKAGE/EXECUTABLE, e.g. cbf_transport_sim/simulator_node')
        pkg, exe = a.plant.split('/', 1)
        ov.setdefault('launch', {})['plant'] = {'package': pkg, 'executable': exe}
    return ov


def duration_arg(text: str) -> float:
    try:
        val = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number of seconds (e.g. 20)') from None
    if not val > 0 or val != val or val == float('inf'):
        raise argparse.ArgumentTypeError(f'{text!r}: the duration must be a finite number of seconds > 0')
    return val


def add_config_option(ap: argparse.ArgumentParser) -> None:
    """``--config FILE``: the scenario file (None: :func:`default_config`)."""
    ap.add_argument('--config', default=None, help='scenario file (default: config/paper.yaml)')


def add_run_options(ap: argparse.ArgumentParser) -> None:
    add_config_option(ap)
    ap.add_argument('--no-cbf', action='store_true', help='switch the conic CBF off')
    ap.add_argument('--variant', choices=('robust', 'printed'), help='controller variant')
    ap.add_argument('--start', choices=('paper', 'smooth'), help='start of the paper path')
    ap.add_argument('--duration', type=duration_arg, help='plant seconds to run')
    ap.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                    help='override a config value, e.g. --set controller.cbf.alpha=4 (repeatable)')
    ap.add_argument('--plant', help='PACKAGE/EXECUTABLE of another plant node (bridge contract)')
    ap.add_argument('--realtime', action='store_true', help='run the plant on the wall clock')


def default_config() -> Path:
    root = os.environ.get('CBF_TRANSPORT_ROOT')
    for base in ([Path(root)] if root else []) + [Path.cwd()]:
        if (base / 'config' / 'paper.yaml').is_file():
            return base / 'config' / 'paper.yaml'
    return Path('config/paper.yaml')
