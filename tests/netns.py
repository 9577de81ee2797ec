"""Emulated hosts for multi-machine tests: Linux network namespaces on a private bridge.

``with Hosts(['sim', 'alloc', 'uav1']) as hosts:`` creates one namespace per host, each with a
veth pair into a switch namespace that holds a bridge; addresses 10.231.<net>.<k>/24 exist only
inside these namespaces. Nothing is added to the machine's own namespace, so no packet can
leave the namespaces the test made. Everything is removed on exit, even when the test fails,
and namespaces left by a killed earlier run (same prefix) are removed first.

ROS discovery inside: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` plus ``ROS_STATIC_PEERS`` =
the other hosts' addresses (unicast to those peers only).
"""

from __future__ import annotations

import os
import shutil
import subprocess


def available() -> str | None:
    """None when namespaces can be made here, else the reason."""
    if shutil.which('ip') is None:
        return 'iproute2 (ip) is not installed'
    if os.geteuid() != 0:
        return 'creating network namespaces needs root'
    probe = f'cbfprobe{os.getpid()}'
    r = subprocess.run(['ip', 'netns', 'add', probe], capture_output=True, text=True)
    if r.returncode != 0:
        return f'ip netns add failed: {r.stderr.strip()}'
    subprocess.run(['ip', 'netns', 'del', probe], capture_output=True)
    return None


def _ip(*args, ns: str | None = None) -> None:
    cmd = (['ip', 'netns', 'exec', ns] if ns else []) + ['ip', *args]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f'{" ".join(cmd)}: {r.stderr.strip()}')


class Hosts:
    def __init__(self, names: list[str], prefix: str | None = None, net: int | None = None):
        self.names = list(names)
        self.prefix = prefix or f'cbf{os.getpid() % 10000}'
        self.net = (os.getpid() % 200) + 20 if net is None else net
        self.switch = f'{self.prefix}sw'
        self.ns = {h: f'{self.prefix}{h}' for h in self.names}
        self.addr = {h: f'10.231.{self.net}.{k + 1}' for k, h in enumerate(self.names)}
        self.link = {h: f'v{k}' for k, h in enumerate(self.names)}

    # -- lifecycle ------------------------------------------------------------------------------
    def __enter__(self):
        self.cleanup()
        try:
            _ip('netns', 'add', self.switch)
            _ip('link', 'add', 'br0', 'type', 'bridge', ns=self.switch)
            _ip('link', 'set', 'br0', 'up', ns=self.switch)
            for h in self.names:
                ns = self.ns[h]
                _ip('netns', 'add', ns)
                _ip('link', 'add', 'eth0', 'netns', ns, 'type', 'veth', 'peer', 'name',
                    self.link[h], 'netns', self.switch)
                _ip('link', 'set', self.link[h], 'master', 'br0', 'up', ns=self.switch)
                _ip('addr', 'add', f'{self.addr[h]}/24', 'dev', 'eth0', ns=ns)
                _ip('link', 'set', 'eth0', 'up', ns=ns)
                _ip('link', 'set', 'lo', 'up', ns=ns)
        except Exception:
            self.cleanup()
            raise
        return self

    def __exit__(self, *exc):
        self.cleanup()

    def cleanup(self) -> None:
        out = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True).stdout
        for line in out.splitlines():
            name = line.split()[0] if line.strip() else ''
            if name.startswith(self.prefix):
                subprocess.run(['ip', 'netns', 'del', name], capture_output=True)

    def existing(self) -> list[str]:
        out = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True).stdout
        return [line.split()[0] for line in out.splitlines()
                if line.strip() and line.split()[0].startswith(self.prefix)]

    # -- use ------------------------------------------------------------------------------------
    def prefix_cmd(self, host: str) -> list[str]:
        """Prepend to a command to run it on ``host``."""
        return ['ip', 'netns', 'exec', self.ns[host]]

    def env(self, host: str, base: dict) -> dict:
        peers = ';'.join(a for h, a in self.addr.items() if h != host)
        return dict(base, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_STATIC_PEERS=peers)

    def cut(self, host: str) -> None:
        """Cut ``host``'s link (its veth goes down): the host is alive but unreachable."""
        _ip('link', 'set', 'eth0', 'down', ns=self.ns[host])

    def restore(self, host: str) -> None:
        _ip('link', 'set', 'eth0', 'up', ns=self.ns[host])
