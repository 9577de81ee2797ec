"""The workspace's commands, found the way ``ros2 run`` finds them (no rclpy).

Every package of the sourced workspace is in the ament index (``AMENT_PREFIX_PATH``); its
executables are ``<prefix>/lib/<package>/<name>``, where colcon installs the package's
``console_scripts``. :func:`workspace_commands` lists them (packages whose prefix is the
workspace's, not the ROS installation's), :func:`resolve` finds one by name, and each command's
one-line description is the first sentence of its entry point's docstring (read with ``ast``,
without importing the module). ``ros2_ws/cbf run`` and the launcher use this one lookup.

``python -m cbf_transport_common.commands [NAME]`` lists the commands, or prints the path of one.
"""

from __future__ import annotations

import ast
import functools
import importlib.metadata
import importlib.util
import os
import sys
from dataclasses import dataclass
from pathlib import Path


class CommandNotFound(LookupError):
    """No executable of that name in the workspace; the message lists the ones there are."""


@dataclass(frozen=True)
class Command:
    name: str          # the executable's name, e.g. ``cbf_launch``
    package: str       # its ROS package, e.g. ``cbf_transport_launch``
    path: str          # <prefix>/lib/<package>/<name>

    @property
    def target(self) -> str:
        """Its entry point, ``module:function`` ('' if it is not a console script)."""
        return _entry_points().get((self.package, self.name), '')

    @property
    def is_node(self) -> bool:
        """A ROS node the launcher starts (its name ends in ``_node`` or ``_plant``), not a user command."""
        return self.name.endswith(('_node', '_plant'))

    def description(self) -> str:
        """The first sentence of the entry point's docstring (its function's, else its module's)."""
        return describe(self.target)


def _system_prefixes() -> set[str]:
    """Prefixes of the ROS installation itself (the venv the wheels are in), not the workspace."""
    out = {os.path.realpath(sys.prefix)}
    venv = os.environ.get('VIRTUAL_ENV')
    if venv:
        out.add(os.path.realpath(venv))
    return out


def workspace_packages() -> dict[str, str]:
    """``{package: prefix}`` of the ament index's packages that belong to the workspace."""
    from ament_index_python.packages import get_packages_with_prefixes
    system = _system_prefixes()
    return {pkg: prefix for pkg, prefix in sorted(get_packages_with_prefixes().items())
            if os.path.realpath(prefix) not in system}


@functools.lru_cache(maxsize=1)
def _entry_points() -> dict[tuple[str, str], str]:
    """``{(package, name): 'module:function'}`` of the workspace packages' console scripts."""
    out = {}
    for dist in importlib.metadata.distributions():
        name = (dist.metadata['Name'] or '').replace('-', '_')
        for ep in dist.entry_points:
            if ep.group == 'console_scripts':
                out[(name, ep.name)] = ep.value
    return out


def workspace_commands() -> list[Command]:
    """Every executable of every workspace package, sorted by name."""
    found = []
    for pkg, prefix in workspace_packages().items():
        folder = Path(prefix) / 'lib' / pkg
        if not folder.is_dir():
            continue
        for exe in sorted(folder.iterdir()):
            if exe.is_file() and os.access(exe, os.X_OK):
                found.append(Command(exe.name, pkg, str(exe)))
    return sorted(found, key=lambda c: (c.is_node, c.name))


def resolve(name: str, package: str | None = None) -> Command:
    """The workspace executable ``name`` (of ``package`` if given); :class:`CommandNotFound`
    with the list of the commands there are otherwise."""
    commands = workspace_commands()
    hits = [c for c in commands if c.name == name and (package is None or c.package == package)]
    if len(hits) == 1:
        return hits[0]
    if len(hits) > 1:
        raise CommandNotFound(f'{name!r} is an executable of several packages '
                              f'({", ".join(c.package for c in hits)}): name the package')
    where = f'package {package!r}' if package else 'the workspace'
    if not commands:
        raise CommandNotFound(f'no command {name!r}: the workspace has no commands at all -- is it built '
                              f'and sourced? (ros2_ws/setup.sh builds it; ros2_ws/cbf sources it)')
    raise CommandNotFound(f'no command {name!r} in {where}. The commands there are:\n' + listing(commands))


def listing(commands: list[Command] | None = None) -> str:
    """One line per command: its name and description (user commands first, then the nodes)."""
    commands = workspace_commands() if commands is None else commands
    width = max((len(c.name) for c in commands), default=0)
    lines = []
    for node in (False, True):
        group = [c for c in commands if c.is_node == node]
        if group:
            lines.append('  nodes (started by cbf_launch):' if node else '  commands:')
            lines += [f'    {c.name:<{width}}  {c.description()}' for c in group]
    return '\n'.join(lines)


def describe(target: str) -> str:
    """The first sentence of the docstring of ``module:function`` (the function's if it has one,
    else the module's), without importing the module; '' if there is none."""
    if not target or ':' not in target:
        return ''
    module, _, func = target.partition(':')
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        return ''
    if spec is None or not spec.origin or not spec.origin.endswith('.py'):
        return ''
    tree = ast.parse(Path(spec.origin).read_text())
    doc = None
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and node.name == func.split('.')[0]:
            doc = ast.get_docstring(node)
    doc = doc or ast.get_docstring(tree) or ''
    return first_sentence(doc)


def first_sentence(doc: str) -> str:
    """The first sentence of a docstring, on one line, without a leading ````name````: label."""
    text = ' '.join(doc.split('\n\n')[0].split())
    if text.startswith('``') and '``:' in text:
        text = text.split('``:', 1)[1].strip()
    for stop in ('. ', ': '):
        k = text.find(stop)
        if 0 < k < 140:
            text = text[:k + 1].rstrip(':').rstrip()
            break
    return text[:1].upper() + text[1:]


def main(argv=None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args:
        print('the workspace\'s commands (ros2_ws/cbf run NAME [ARGS...]; NAME --help says more):')
        print(listing())
        return 0
    try:
        print(resolve(args[0]).path)
    except CommandNotFound as exc:
        print(exc, file=sys.stderr)
        return 127
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
