"""Node processes forked from one process that has imported them (``launch.start: fork``).

A node of this workspace spends about a second of CPU importing (numpy, scipy, osqp, numba,
rclpy, the messages) before it does anything, and a launch starts five to eight of them on two
cores. The *zygote* is one process that imports the modules of every node of the launch once and
then forks a child per node: the child has everything imported already, sets itself up as a
fresh process would (its own session, environment, working folder, argv, nice value, stdout and
stderr on the launcher's pipe, SIGTERM when the zygote dies) and runs the node's entry point. The
zygote forks before any ROS context exists, so each child creates its own DDS participant as a
node started by ``ros2 run`` does.

Launcher side: :class:`Zygote` starts the zygote (``python -m cbf_transport_launch.zygote``) and
:meth:`Zygote.spawn` returns a :class:`ForkedProcess`, which answers what the launcher asks of a
``subprocess.Popen`` (``pid``, ``stdout``, ``poll``, ``wait``, ``returncode``). A node is forked
only when its program is a Python script of this interpreter and its environment is the
zygote's (the modules read some variables when imported); :meth:`Zygote.can_fork` says so, and
anything else (a bridge's own command, a network-namespace prefix) is started with ``Popen``.

The protocol is one message per datagram on a ``SOCK_SEQPACKET`` socket pair, JSON: a request
``{"id", "argv", "env", "cwd", "nice"}`` with the write end of the child's output pipe attached
(``SCM_RIGHTS``); the replies ``{"id", "pid"}`` (or ``{"id", "error"}``) and, when a child ends,
``{"exit": pid, "code": returncode}`` (negative: the signal that ended it, as ``Popen`` says).
"""

from __future__ import annotations

import json
import os
import re
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from cbf_transport_common.lifetime import die_with_parent

_MAX = 1 << 20      # largest message [bytes]: a request carries the environment
_ENTRY = re.compile(r"load_entry_point\('([^']+)', 'console_scripts', '([^']+)'\)")


def python_script(path: str) -> bool:
    """Whether ``path`` is a Python script run by this interpreter (its ``#!`` line names it)."""
    try:
        with open(path, 'rb') as f:
            first = f.readline(4096)
    except OSError:
        return False
    if not first.startswith(b'#!'):
        return False
    interp = first[2:].strip().split(b' ')[0].decode(errors='replace')
    return os.path.realpath(interp) == os.path.realpath(sys.executable) or interp == sys.executable


class ZygoteError(RuntimeError):
    pass


class ForkedProcess:
    """A node forked by the zygote, seen as a ``subprocess.Popen`` is (its exit status comes
    from the zygote, which is its parent)."""

    forked = True

    def __init__(self, pid: int, stdout, args: list[str]):
        self.pid = pid
        self.args = args
        self.stdout = stdout
        self.returncode: int | None = None
        self._done = threading.Event()

    def _ended(self, code: int) -> None:
        if self.returncode is None:
            self.returncode = code
            self._done.set()

    def poll(self) -> int | None:
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        if not self._done.wait(timeout):
            raise subprocess.TimeoutExpired(self.args, timeout)
        return self.returncode

    def send_signal(self, sig: int) -> None:
        if self.returncode is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


class Zygote:
    """The launcher's handle on a zygote that has imported the entry points of ``programs``
    (paths of console scripts). ``env`` is the environment of the zygote and of every node it
    forks. Use as a context manager, or call :meth:`close` when every node has ended."""

    def __init__(self, programs: list[str], env: dict, *, start_timeout: float = 120.0):
        self.env = dict(env)
        self.start_timeout = start_timeout
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self._sock = ours
        self.proc = subprocess.Popen(
            [sys.executable, '-u', '-m', 'cbf_transport_launch.zygote', str(theirs.fileno()), *programs],
            env=self.env, pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL,
            start_new_session=True, preexec_fn=die_with_parent(signal.SIGTERM))
        theirs.close()
        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self._replies: dict[int, dict] = {}
        self._children: dict[int, ForkedProcess] = {}
        self._exits: dict[int, int] = {}     # exits reported before their pid reply was read
        self._next = 0
        self._closed = False
        self._reader = threading.Thread(target=self._read, name='zygote-reader', daemon=True)
        self._reader.start()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def can_fork(self, cmd: list[str], env: dict) -> bool:
        """Whether ``cmd`` (optionally behind ``nice -n N``) is a Python script this zygote can
        fork with environment ``env``."""
        prog = cmd[3:] if cmd[:2] == ['nice', '-n'] else cmd
        return bool(prog) and not self._closed and env == self.env and python_script(prog[0])

    def spawn(self, cmd: list[str], cwd: str | None = None) -> ForkedProcess:
        """Fork a node running ``cmd`` (``can_fork`` must hold); its output (stdout and stderr)
        is the returned process's ``stdout``, a text stream read line by line."""
        nice = 0
        if cmd[:2] == ['nice', '-n']:
            nice, cmd = int(cmd[2]), cmd[3:]
        r, w = os.pipe()
        with self._lock:
            rid = self._next
            self._next += 1
        msg = json.dumps({'id': rid, 'argv': cmd, 'env': self.env, 'cwd': cwd or os.getcwd(),
                          'nice': nice}).encode()
        try:
            socket.send_fds(self._sock, [msg], [w])
        except OSError as exc:
            os.close(r)
            raise ZygoteError(f'the zygote does not take requests ({exc})') from None
        finally:
            os.close(w)
        deadline = time.monotonic() + self.start_timeout
        with self._cond:
            while rid not in self._replies:
                left = deadline - time.monotonic()
                if self._closed or left <= 0:
                    os.close(r)
                    why = 'it ended' if self._closed else f'no answer in {self.start_timeout:g} s'
                    raise ZygoteError(f'the zygote could not start {cmd[0]}: {why}')
                self._cond.wait(min(left, 0.5))
            reply = self._replies.pop(rid)
            if 'error' in reply:
                os.close(r)
                raise ZygoteError(f'the zygote could not start {cmd[0]}: {reply["error"]}')
            p = ForkedProcess(reply['pid'], open(r, 'r', buffering=1, errors='replace'), cmd)
            self._children[p.pid] = p
            if p.pid in self._exits:
                p._ended(self._exits.pop(p.pid))
        return p

    def _read(self) -> None:
        while True:
            try:
                data = self._sock.recv(_MAX)
            except OSError:
                data = b''
            if not data:
                break
            m = json.loads(data)
            with self._cond:
                if 'exit' in m:
                    child = self._children.get(m['exit'])
                    if child is None:
                        self._exits[m['exit']] = m['code']
                    else:
                        child._ended(m['code'])
                else:
                    self._replies[m['id']] = m
                self._cond.notify_all()
        # the zygote is gone: its children got SIGTERM from the kernel (PR_SET_PDEATHSIG);
        # make sure nothing of theirs is left, and say they were killed
        with self._cond:
            self._closed = True
            for child in self._children.values():
                if child.returncode is None:
                    try:
                        os.killpg(child.pid, signal.SIGKILL)
                    except (ProcessLookupError, PermissionError):
                        pass
                    child._ended(-signal.SIGKILL)
            self._cond.notify_all()

    def close(self, timeout: float = 5.0) -> None:
        """End the zygote (its children, if any still run, get SIGTERM from the kernel)."""
        try:
            self._sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(timeout)
        self._reader.join(timeout)
        self._sock.close()


# -- the zygote process ---------------------------------------------------------------------------
def _entry_point(script: str):
    """The function a console script calls (None: not one, or it does not import)."""
    m = _ENTRY.search(Path(script).read_text(errors='replace'))
    if m is None:
        return None
    from importlib.metadata import distribution
    for ep in distribution(m.group(1)).entry_points:
        if ep.group == 'console_scripts' and ep.name == m.group(2):
            return ep.load()
    return None


def _set_name(name: str) -> None:
    """The process's name as ``ps -o comm``, ``top`` and ``pgrep`` show it (its command line
    stays the zygote's)."""
    try:
        import ctypes
        ctypes.CDLL(None).prctl(15, name.encode()[:15], 0, 0, 0)      # PR_SET_NAME
    except (OSError, AttributeError):
        pass


def _run_child(req: dict, fd: int, mains: dict, close: list[int], pdeath) -> None:
    """In the forked child: become the node's process and run it; never returns."""
    code = 1
    try:
        os.setsid()
        pdeath()
        signal.set_wakeup_fd(-1)
        for s in (signal.SIGTERM, signal.SIGCHLD, signal.SIGHUP, signal.SIGPIPE):
            signal.signal(s, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        for c in close:
            os.close(c)
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.close(null)
        os.close(fd)
        os.chdir(req['cwd'])
        os.environ.clear()
        os.environ.update(req['env'])
        if req['nice']:
            os.nice(req['nice'])
        argv = req['argv']
        sys.argv = list(argv)
        _set_name(os.path.basename(argv[0]))
        main = mains.get(argv[0])
        if main is not None:
            code = main()
        else:
            import runpy
            runpy.run_path(argv[0], run_name='__main__')
            code = 0
    except SystemExit as exc:
        code = exc.code
    except KeyboardInterrupt:
        # as the interpreter does: the traceback, then death by SIGINT
        import traceback
        traceback.print_exc()
        sys.stdout.flush()
        sys.stderr.flush()
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGINT)
    except BaseException:
        import traceback
        traceback.print_exc()
        code = 1
    if code is None:
        code = 0
    elif not isinstance(code, int):
        print(code, file=sys.stderr)
        code = 1
    try:
        import atexit
        atexit._run_exitfuncs()
        sys.stdout.flush()
        sys.stderr.flush()
    finally:
        os._exit(code & 0xFF)


def serve(sock: socket.socket, programs: list[str]) -> int:
    """The zygote's loop: import the programs' entry points, then fork one child per request
    until the launcher closes its end; report each child's end."""
    mains = {}
    for prog in programs:
        try:
            main = _entry_point(prog)
        except Exception as exc:        # the node itself will say what is wrong when it runs
            print(f'[zygote] {prog}: not preloaded ({type(exc).__name__}: {exc})', file=sys.stderr)
            continue
        if main is not None:
            mains[prog] = main
    wake_r, wake_w = os.pipe()
    os.set_blocking(wake_w, False)
    os.set_blocking(wake_r, False)
    signal.set_wakeup_fd(wake_w)
    signal.signal(signal.SIGCHLD, lambda *_: None)
    signal.signal(signal.SIGINT, signal.SIG_IGN)      # the launcher stops the nodes, then this
    running: set[int] = set()
    pdeath = die_with_parent(signal.SIGTERM)        # made here: it names this process as the parent

    def send(obj: dict) -> None:
        try:
            sock.send(json.dumps(obj).encode())
        except OSError:
            pass

    def reap() -> None:
        while running:
            try:
                pid, status = os.waitpid(-1, os.WNOHANG)
            except ChildProcessError:
                return
            if pid == 0:
                return
            running.discard(pid)
            send({'exit': pid, 'code': os.waitstatus_to_exitcode(status)})

    open_ = True
    while open_ or running:
        ready, _, _ = select.select([sock, wake_r] if open_ else [wake_r], [], [], 1.0)
        if wake_r in ready:
            try:
                while os.read(wake_r, 512):
                    pass
            except BlockingIOError:
                pass
        reap()
        if sock in ready:
            try:
                data, fds, _, _ = socket.recv_fds(sock, _MAX, 1)
            except OSError:
                data, fds = b'', []
            if not data:
                open_ = False       # the launcher is done: wait for the children still running
                continue
            req = json.loads(data)
            if not fds:
                send({'id': req['id'], 'error': 'no output pipe came with the request'})
                continue
            sys.stdout.flush()
            sys.stderr.flush()
            try:
                pid = os.fork()
            except OSError as exc:
                os.close(fds[0])
                send({'id': req['id'], 'error': f'fork failed: {exc}'})
                continue
            if pid == 0:
                _run_child(req, fds[0], mains, [sock.fileno(), wake_r, wake_w], pdeath)
            os.close(fds[0])
            running.add(pid)
            send({'id': req['id'], 'pid': pid})
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    sock = socket.socket(fileno=int(argv[0]))
    return serve(sock, argv[1:])


if __name__ == '__main__':
    sys.exit(main())
