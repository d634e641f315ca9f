"""Every package is a proper ament_python package (so colcon build + ros2 run work)."""

from __future__ import annotations

import ast
import configparser
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ['teleop_core', 'teleop_master', 'teleop_slave', 'teleop_channel', 'teleop_lmi']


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
