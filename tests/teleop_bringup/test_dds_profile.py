"""Choice and check of the Fast DDS profile file (no DDS)."""

from __future__ import annotations

from pathlib import Path

import pytest

from teleop_bringup.dds_profile import PROFILE_ENV, resolve_dds_profile
from teleop_runtime.errors import DdsProfileError

REPO = Path(__file__).resolve().parents[2]
PROFILE_XML = ('<?xml version="1.0"?><profiles xmlns="http://www.eprosima.com/XMLSchemas/'
               'fastRTPS_Profiles"><data_writer profile_name="w" is_default_profile="true"/>'
               '</profiles>')


@pytest.fixture
def config_dir(tmp_path: Path) -> Path:
    (tmp_path / 'teleop.yaml').write_text('{}\n')
    return tmp_path


def test_the_repository_profile_is_found_beside_the_config_and_is_valid() -> None:
    path, why = resolve_dds_profile(None, REPO / 'config' / 'teleop.yaml', {})
    assert path == REPO / 'config' / 'fastdds.xml'
    assert 'beside' in why


def test_order_option_then_environment_then_beside_the_config(config_dir: Path) -> None:
    config = config_dir / 'teleop.yaml'
    beside = config_dir / 'fastdds.xml'
    other = config_dir / 'other.xml'
    beside.write_text(PROFILE_XML)
    other.write_text(PROFILE_XML)
    assert resolve_dds_profile(None, config, {})[0] == beside
    env = {PROFILE_ENV: str(other)}
    assert resolve_dds_profile(None, config, env)[0] == other
    assert resolve_dds_profile(str(beside), config, env)[0] == beside
    assert resolve_dds_profile('none', config, env) == (None, resolve_dds_profile(
        'None', config, {})[1])
    beside.unlink()
    path, why = resolve_dds_profile(None, config, {})
    assert path is None
    assert 'not found' in why
    assert resolve_dds_profile(None, config, {PROFILE_ENV: ''})[0] is None  # empty = unset


def test_dds_root_element_is_accepted(config_dir: Path) -> None:
    f = config_dir / 'p.xml'
    f.write_text('<dds><profiles/></dds>')
    assert resolve_dds_profile(str(f), config_dir / 'teleop.yaml', {})[0] == f


@pytest.mark.parametrize(('content', 'match'), [
    (None, 'no such file'),
    ('<profiles><data_writer>', 'not well-formed XML'),
    ('<ros__parameters/>', r'root element is <ros__parameters>'),
])
def test_bad_profiles_are_refused_with_the_reason(config_dir: Path, content: str | None,
                                                  match: str) -> None:
    f = config_dir / 'bad.xml'
    if content is not None:
        f.write_text(content)
    with pytest.raises(DdsProfileError, match=match):
        resolve_dds_profile(str(f), config_dir / 'teleop.yaml', {})
    # The same check applies to a file named by the environment.
    with pytest.raises(DdsProfileError, match=match):
        resolve_dds_profile(None, config_dir / 'teleop.yaml', {PROFILE_ENV: str(f)})


def test_launcher_refuses_a_bad_profile_before_anything_starts(
        config_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """teleop-launch exits 2 naming the file, before the gate and before any node."""
    from teleop_bringup.launcher import EXIT_CONFIG, main

    bad = config_dir / 'bad.xml'
    bad.write_text('<profiles>')
    code = main(['--config', str(REPO / 'config' / 'teleop.yaml'), '--dds-profile', str(bad)])
    err = capsys.readouterr()
    assert code == EXIT_CONFIG
    assert f'Fast DDS profile {bad}: not well-formed XML' in err.err
    assert 'LMI gate' not in err.out
    assert 'starting' not in err.out
