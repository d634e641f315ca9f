"""Every package is a proper ament_python package (so colcon build + ros2 run work)."""

from __future__ import annotations

import ast
import configparser
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from teleop_bringup.workspace import package_dirs

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = [p.name for p in package_dirs(ROOT / 'src')]


@pytest.mark.parametrize('pkg', PACKAGES)
def test_ament_python_layout(pkg: str) -> None:
    base = ROOT / 'src' / pkg
    root = ET.parse(base / 'package.xml').getroot()
    assert root.tag == 'package'
    assert root.get('format') == '3'
    assert root.findtext('name') == pkg
    assert root.findtext('export/build_type') == 'ament_python'
    assert (base / 'resource' / pkg).is_file()
    assert (base / pkg / '__init__.py').is_file()
    cfg = configparser.ConfigParser()
    cfg.read(base / 'setup.cfg')
    assert cfg['develop']['script_dir'] == f'$base/lib/{pkg}'
    assert cfg['install']['install_scripts'] == f'$base/lib/{pkg}'
    setup = (base / 'setup.py').read_text()
    ast.parse(setup)
    assert "'share/ament_index/resource_index/packages'" in setup


def test_core_never_imports_rclpy() -> None:
    for path in (ROOT / 'src' / 'teleop_core').rglob('*.py'):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ''] if isinstance(node, ast.ImportFrom) else [])
            assert not any(n.split('.')[0] == 'rclpy' for n in names), path


def _console_scripts(pkg: str) -> dict[str, str]:
    tree = ast.parse((ROOT / 'src' / pkg / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values, strict=True):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    assert isinstance(value, ast.List)
                    entries = [ast.literal_eval(e) for e in value.elts]
                    return dict(tuple(s.strip() for s in e.split('=')) for e in entries)
    return {}


def test_launch_file_starts_executables_the_packages_install() -> None:
    """The launch file starts only executables that its packages install.

    Its nodes are those of the node plan (``teleop_bringup.plan``, which teleop-launch starts
    too): every (package, executable) is a console script of that package, and every entry
    point names an importable callable.
    """
    import importlib

    from teleop_bringup.plan import PlanOptions, node_plan

    nodes = [(n.package, n.executable) for arm in ('sim', 'driver')
             for n in node_plan(PlanOptions(bag='bag', arm=arm))]
    assert {exe for _, exe in nodes} >= {'master', 'slave', 'channel', 'operator', 'recorder'}
    for pkg, exe in nodes:
        assert exe in _console_scripts(pkg), (pkg, exe)
    for pkg in PACKAGES:
        for target in _console_scripts(pkg).values():
            module, _, func = target.partition(':')
            assert callable(getattr(importlib.import_module(module), func)), target


def _imported_workspace_packages(pkg: str) -> set[str]:
    """Workspace packages that the modules of ``pkg`` import (any import statement)."""
    names: set[str] = set()
    base = ROOT / 'src' / pkg
    for path in [*(base / pkg).rglob('*.py'), *(base / 'launch').glob('*.py')]:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split('.')[0])
    return (names & set(PACKAGES)) - {pkg}


def _declared_depends(pkg: str) -> set[str]:
    root = ET.parse(ROOT / 'src' / pkg / 'package.xml').getroot()
    return {e.text or '' for e in root if e.tag in ('depend', 'exec_depend')} & set(PACKAGES)


@pytest.mark.parametrize('pkg', PACKAGES)
def test_imports_follow_the_declared_dependencies(pkg: str) -> None:
    """A package imports only workspace packages its package.xml declares."""
    undeclared = _imported_workspace_packages(pkg) - _declared_depends(pkg)
    assert not undeclared, f'{pkg} imports {sorted(undeclared)} without declaring them'


def test_dependencies_point_one_way() -> None:
    """The declared dependencies between the workspace's packages have no cycle."""
    graph = {pkg: _declared_depends(pkg) for pkg in PACKAGES}
    done: set[str] = set()

    def visit(pkg: str, path: tuple[str, ...]) -> None:
        assert pkg not in path, f"dependency cycle: {' -> '.join((*path, pkg))}"
        if pkg in done:
            return
        for dep in graph[pkg]:
            visit(dep, (*path, pkg))
        done.add(pkg)

    for pkg in PACKAGES:
        visit(pkg, ())


def test_package_list_is_read_from_package_xml(tmp_path: Path) -> None:
    """The package list is read from src/*/package.xml, so a new package joins every check."""
    for name in ('pkg_a', 'pkg_b'):
        (tmp_path / name).mkdir()
        (tmp_path / name / 'package.xml').write_text('<package/>')
    assert [p.name for p in package_dirs(tmp_path)] == ['pkg_a', 'pkg_b']


@pytest.mark.parametrize('pkg', PACKAGES)
def test_every_entry_point_module_runs_as_main(pkg: str) -> None:
    """The launcher and the test harness start nodes as ``python -m <module>``: it must run main."""
    for target in _console_scripts(pkg).values():
        module = target.partition(':')[0]
        path = ROOT / 'src' / pkg / (module.replace('.', '/') + '.py')
        assert "if __name__ == '__main__':" in path.read_text(), module


LONG_MARK = '# Long on purpose:'
"""A comment that starts with this, right above a function, says why it may exceed the limit."""

MAX_FUNCTION_LINES = 60


def _long_functions(path: Path) -> list[str]:
    """Functions of ``path`` longer than the limit (docstring excluded) without a reason."""
    text = path.read_text()
    lines = text.splitlines()
    out = []
    for node in ast.walk(ast.parse(text)):
        if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        body = node.body
        first = body[0]
        if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and len(body) > 1:
            first = body[1]
        length = (node.end_lineno or node.lineno) - first.lineno + 1
        top = min([node.lineno, *(d.lineno for d in node.decorator_list)])
        above = lines[max(0, top - 4):top - 1]
        if length > MAX_FUNCTION_LINES and not any(LONG_MARK in ln for ln in above):
            out.append(f'{path}:{node.lineno} {node.name} ({length} lines)')
    return out


def test_functions_are_short_or_say_why() -> None:
    """Every function in src/ fits on a screen, or the comment above it says why not."""
    found = [f for path in sorted((ROOT / 'src').rglob('*.py')) if path.name != 'setup.py'
             for f in _long_functions(path)]
    assert not found, '\n'.join(found)


def test_long_function_check_sees_both_sides(tmp_path: Path) -> None:
    """The check flags a 61-line body, passes a 60-line one and one marked with a reason."""
    def source(n: int, mark: str = '') -> str:
        body = ''.join(f'    x{i} = {i}\n' for i in range(n))
        return f'{mark}def f():\n    """Doc."""\n{body}'

    cases = {'long': source(61), 'fits': source(60), 'marked': source(61, f'{LONG_MARK} why\n')}
    flagged = set()
    for name, text in cases.items():
        path = tmp_path / f'{name}.py'
        path.write_text(text)
        if _long_functions(path):
            flagged.add(name)
    assert flagged == {'long'}
