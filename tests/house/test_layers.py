"""The package structure, checked (docs/architecture.md): the import layers hold (import-linter's
contracts in ``.importlinter``: no package imports one above it, the controllers import no plant),
there is no import circle inside a package, and every ``package.xml`` declares each ROS package
its code imports."""

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / 'src'


def _packages() -> dict[str, Path]:
    """``{name: folder}`` of every ament_python package under src/ (its module folder is name/name)."""
    return {p.parent.name: p.parent for p in sorted(SRC.glob('*/package.xml')) if (p.parent / p.parent.name).is_dir()}


def _imports(folder: Path) -> set[str]:
    """Top-level names of every module imported anywhere in ``folder``'s Python files (in
    functions too), relative imports excluded."""
    out = set()
    for f in folder.rglob('*.py'):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Import):
                out |= {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                out.add(node.module.split('.')[0])
    return out


def _declared(package_xml: Path) -> set[str]:
    text = package_xml.read_text()
    return set(re.findall(r'<(?:exec_|build_)?depend>\s*([\w-]+)\s*</', text))


def test_import_layers_hold():
    r = subprocess.run([str(Path(sys.executable).with_name('lint-imports')), '--config', str(ROOT / '.importlinter'),
                        '--no-cache'], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and 'BROKEN' not in r.stdout, r.stdout + r.stderr
    assert 'Contracts: 2 kept, 0 broken.' in r.stdout, r.stdout


def test_every_package_xml_declares_the_ros_packages_its_code_imports():
    from ament_index_python.packages import get_packages_with_prefixes
    # the workspace's packages and the ROS packages of the venv (the wheels: share/<pkg>/package.xml)
    ros_packages = set(get_packages_with_prefixes()) | {
        d.name for d in (Path(sys.prefix) / 'share').iterdir() if (d / 'package.xml').is_file()}
    assert {'rclpy', 'std_msgs', 'cbf_transport_msgs'} <= ros_packages, sorted(ros_packages)
    packages = _packages()
    assert len(packages) >= 12, f'found only {sorted(packages)} under src/'
    missing = {}
    for name, folder in packages.items():
        used = (_imports(folder / name) & ros_packages) - {name}
        lacking = used - _declared(folder / 'package.xml')
        if lacking:
            missing[name] = sorted(lacking)
    assert not missing, f'declare these as <exec_depend> in the package.xml of each package: {missing}'


@pytest.mark.parametrize('name', sorted(_packages()))
def test_no_import_circle_inside_a_package(name):
    """Module-level imports between the modules of one package form no cycle (a circle that only
    works because some import sits inside a function counts too: every import is followed)."""
    import grimp
    graph = grimp.build_graph(name, cache_dir=None)
    modules = sorted(graph.modules)
    # depth-first search for a cycle among the package's own modules
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for nxt in sorted(graph.find_modules_directly_imported_by(m)):
            if not nxt.startswith(name):
                continue
            if state.get(nxt) == 1:
                raise AssertionError('import circle: ' + ' -> '.join(stack[stack.index(nxt):] + [nxt]))
            if nxt not in state:
                visit(nxt)
        stack.pop()
        state[m] = 2
    for m in modules:
        if m not in state:
            visit(m)
