"""A ROS_DOMAIN_ID of its own for every run, so concurrent runs on one machine cannot hear
each other. Reservation is an exclusive ``flock`` on ``$TMPDIR/cbf_transport_domains/<id>.lock``,
held for as long as the returned object lives; the kernel releases it when the process dies,
so a crashed run never leaks an id.
"""

from __future__ import annotations

import fcntl
import os
import tempfile

# Domain ids 0..101 map to UDP ports outside Linux's ephemeral range; 0 is everyone's default.
FIRST, LAST = 10, 99


class DomainReservation:
    def __init__(self, domain_id: int, handle=None):
        self.domain_id = domain_id
        self._handle = handle

    def release(self) -> None:
        if self._handle is not None:
            self._handle.close()
            self._handle = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


def reserve_domain_id(env: dict | None = None) -> DomainReservation:
    """Honour an explicit ``ROS_DOMAIN_ID`` in ``env`` (default ``os.environ``), else reserve
    the first free id in ``[FIRST, LAST]``."""
    env = os.environ if env is None else env
    given = env.get('ROS_DOMAIN_ID', '').strip()
    if given:
        if not given.isdigit() or not 0 <= int(given) <= 232:
            raise ValueError(f'ROS_DOMAIN_ID={given!r} is not a domain id: use an integer 0..232 '
                             f'(or unset it and a free one is picked)')
        return DomainReservation(int(given))
    folder = os.path.join(tempfile.gettempdir(), 'cbf_transport_domains')
    os.makedirs(folder, exist_ok=True)
    start = FIRST + os.getpid() % (LAST - FIRST + 1)
    for k in range(LAST - FIRST + 1):
        did = FIRST + (start - FIRST + k) % (LAST - FIRST + 1)
        handle = open(os.path.join(folder, f'{did}.lock'), 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return DomainReservation(did, handle)
    raise RuntimeError(f'every ROS domain id {FIRST}..{LAST} is in use by other cbf_transport runs '
                       f'on this machine; stop some, or set ROS_DOMAIN_ID explicitly')


#: Discovery stays on this machine unless the user asks for another range.
DEFAULT_DISCOVERY_RANGE = 'LOCALHOST'


def local_discovery(env: dict | None = None) -> dict:
    """``env`` (default: this process's) with ROS_AUTOMATIC_DISCOVERY_RANGE set to LOCALHOST
    unless it already names a range."""
    out = dict(os.environ if env is None else env)
    out['ROS_AUTOMATIC_DISCOVERY_RANGE'] = out.get('ROS_AUTOMATIC_DISCOVERY_RANGE') or DEFAULT_DISCOVERY_RANGE
    return out


def main(argv=None) -> int:
    """``python -m cbf_transport_common.domain [NAME [ARGS...]]`` (``ros2_ws/cbf run``): run the
    workspace command NAME (found as ``ros2 run`` finds it: ``commands.resolve``), or a program
    on PATH (``python``, ``bash``, ...), with a reserved ``ROS_DOMAIN_ID`` (held until it exits)
    and loopback discovery, unless the caller set ``ROS_DOMAIN_ID`` explicitly. With no NAME:
    the list of the workspace's commands."""
    import shutil
    import sys

    from .commands import CommandNotFound, listing, resolve
    from .lifetime import call_forwarding
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ('-h', '--help'):
        print('ros2_ws/cbf run NAME [ARGS...]: a command of the workspace (NAME --help says more), or any '
              'program on PATH, with a ROS domain of its own. The commands:')
        print(listing())
        return 0
    name = args[0]
    if '/' not in name:
        try:
            args[0] = resolve(name).path
        except CommandNotFound as exc:
            if shutil.which(name) is None:
                print(f'ros2_ws/cbf run: {exc}\n(and no program {name!r} on PATH)', file=sys.stderr)
                return 127
    elif not (os.path.isfile(name) and os.access(name, os.X_OK)):
        print(f'ros2_ws/cbf run: {name}: no such executable file', file=sys.stderr)
        return 127
    with reserve_domain_id() as res:
        env = local_discovery(dict(os.environ, ROS_DOMAIN_ID=str(res.domain_id)))
        return call_forwarding(args, env)


if __name__ == '__main__':
    raise SystemExit(main())
