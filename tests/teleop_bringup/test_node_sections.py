"""Node sections of the parameter file and the run length, refused before any node starts."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from teleop_bringup.cli import EXIT_CONFIG, main
from teleop_bringup.node_sections import NODE_PARAMS, check_node_sections
from teleop_bringup.plan import PlanOptions, node_plan
from teleop_core.errors import ConfigError

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / 'config' / 'teleop.yaml'


def _with(tmp_path: Path, section: str, **values: Any) -> Path:
    doc = yaml.safe_load(CONFIG.read_text())
    doc.setdefault(section, {'ros__parameters': {}})['ros__parameters'].update(values)
    path = tmp_path / 'c.yaml'
    path.write_text(yaml.safe_dump(doc))
    return path


def test_every_node_of_a_run_has_its_specs() -> None:
    assert {n.name for n in node_plan(PlanOptions(bag='b', arm='driver'))} == set(NODE_PARAMS)


def test_the_shipped_file_passes() -> None:
    check_node_sections(CONFIG)


@pytest.mark.parametrize(('section', 'values', 'message'), [
    ('/master', {'loop_rate': 0.0}, r"'/master'.*'loop_rate' = 0.0 is out of range: must be >= 1"),
    ('/master', {'loop_rate': 250}, r"'loop_rate' must be a floating-point number"),
    ('/channel', {'delivery_leed': 0.0}, r"unknown parameter 'delivery_leed' \(did you mean "
                                         r"'delivery_lead'"),
    ('/slave', {'channel.forward_delay': 0.5}, r"shared scenario parameter; set it under '/\*\*'"),
    ('/recorder', {'qos': {'depth': 0}}, r"'qos.depth' = 0 is out of range"),
    ('/mastr', {'loop_rate': 250.0}, r"section '/mastr' is not a node of the run \(did you mean "
                                     r"'/master'"),
])
def test_bad_node_section_is_refused_naming_key_and_bound(
        tmp_path: Path, section: str, values: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        check_node_sections(_with(tmp_path, section, **values))


def test_values_at_the_bounds_pass(tmp_path: Path) -> None:
    check_node_sections(_with(tmp_path, '/master', loop_rate=1.0))
    check_node_sections(_with(tmp_path, '/channel', delivery_threads=64))
    with pytest.raises(ConfigError, match='must be <= 64'):
        check_node_sections(_with(tmp_path, '/channel', delivery_threads=65))


def test_launcher_refuses_a_bad_node_section_with_exit_2_before_any_start(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    from teleop_bringup import steps

    monkeypatch.setattr(steps, 'start', lambda *a: pytest.fail('a node was started'))
    assert main(['--config', str(_with(tmp_path, '/master', loop_rate=0.0))]) == EXIT_CONFIG
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert 'loop_rate' in err[0]


@pytest.mark.parametrize('duration', ['1e6', '86401', '0', '-1', 'nan', 'inf'])
def test_run_length_out_of_range_is_refused_up_front(
        duration: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    from teleop_bringup import steps

    monkeypatch.setattr(steps, 'start', lambda *a: pytest.fail('a node was started'))
    assert main(['--config', str(CONFIG), '--duration', duration]) == EXIT_CONFIG
    assert "'scenario.duration' (--duration)" in capsys.readouterr().err
