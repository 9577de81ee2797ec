"""Session-wide guards: no test starts ROS outside loopback discovery; the workers share the
machine (tests/machine.py: a test marked ``realtime`` runs alone)."""

import os
import shutil
import tempfile
from pathlib import Path

import machine
import pytest

# Set before anything imports rclpy: every ROS participant of the tests (this process and its
# children) discovers peers on loopback only. An explicit other range is refused.
_range = os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
if _range != 'LOCALHOST':
    raise pytest.UsageError(f'ROS_AUTOMATIC_DISCOVERY_RANGE={_range}: the tests only run with '
                            'LOCALHOST discovery; unset it')
# Each ROS test reserves its own domain (tests/rosutil.py); nothing uses the shared default.
os.environ.pop('ROS_DOMAIN_ID', None)

_MACHINE_DIR = 'CBF_TEST_MACHINE_DIR'


def pytest_configure(config):
    # the first process of the run (the controller under xdist) makes the lock folder; the
    # workers it starts afterwards inherit the variable
    if not hasattr(config, 'workerinput') and _MACHINE_DIR not in os.environ:
        os.environ[_MACHINE_DIR] = tempfile.mkdtemp(prefix='cbf-test-machine-')
        config._cbf_machine_dir = os.environ[_MACHINE_DIR]
    machine.set_dir(Path(os.environ[_MACHINE_DIR]))


def pytest_unconfigure(config):
    made = getattr(config, '_cbf_machine_dir', None)
    if made:
        shutil.rmtree(made, ignore_errors=True)
        os.environ.pop(_MACHINE_DIR, None)


_SUMMARY: list = []        # lines the xdist workers sent (``workeroutput['summary_lines']``)


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error):
    _SUMMARY.extend(getattr(node, 'workeroutput', {}).get('summary_lines', []))


def pytest_terminal_summary(terminalreporter):
    lines = list(_SUMMARY)
    if not hasattr(terminalreporter.config, 'workerinput') and _MACHINE_DIR in os.environ:
        lines += machine.summary(Path(os.environ[_MACHINE_DIR]))
    for line in lines:
        terminalreporter.write_line(line)


def pytest_collection_modifyitems(config, items):
    """The longest module first (the doc test: every command of the docs, in a clone of its own),
    then the modules with a test marked ``slow``, then the rest, and last the modules with a test
    marked ``realtime`` (each module's tests in their own order). The workers take a file at a
    time: short files late keep them ending together, and a test that needs the machine alone waits
    least at the end, when what runs beside it is short, not beside the doc test's long blocks."""
    def rank(item):
        mod = getattr(item, 'module', None)
        if getattr(mod, 'HOLDS_THE_MACHINE_ITSELF', False):
            return 0
        return 3 if mod in marked['realtime'] else 1 if mod in marked['slow'] else 2
    marked = {m: {getattr(it, 'module', None) for it in items if it.get_closest_marker(m) is not None}
              for m in ('slow', 'realtime')}
    items.sort(key=rank)


@pytest.hookimpl(wrapper=True, tryfirst=True)    # outside pytest-timeout's: a wait is no test time
def pytest_runtest_protocol(item, nextitem):
    """Each test holds the machine through its set-up, call and tear-down (module fixtures
    included): exclusively when marked ``realtime``, shared otherwise. A module that holds it
    itself, part by part (``HOLDS_THE_MACHINE_ITSELF``: the doc test, block by block), is left to."""
    if getattr(getattr(item, 'module', None), 'HOLDS_THE_MACHINE_ITSELF', False):
        return (yield)
    with machine.hold(exclusive=item.get_closest_marker('realtime') is not None, what=item.nodeid):
        return (yield)


@pytest.fixture
def ros():
    """An isolated ROS context (own domain id, loopback discovery) with a spinning executor."""
    from rosutil import ros_domain
    with ros_domain() as ctx:
        yield ctx
