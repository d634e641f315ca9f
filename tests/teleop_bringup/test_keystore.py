"""The SROS2 keystore of a run: every enclave checked up front, each process in its own."""

from __future__ import annotations

from pathlib import Path

import pytest

from teleop_bringup import cli
from teleop_bringup.keystore import ENCLAVE_ENV, KeystoreError, secure_plan, secure_run
from teleop_bringup.plan import PlanOptions, node_plan
from tests.ros_harness import CONFIG

PLAN = node_plan(PlanOptions(bag='bag'))


def _keystore(root: Path, names: list[str]) -> Path:
    for name in names:
        (root / 'enclaves' / 'teleop' / name).mkdir(parents=True)
    return root


def test_every_node_gets_the_security_variables_and_its_own_enclave(tmp_path: Path) -> None:
    ks = _keystore(tmp_path / 'ks', [n.name for n in PLAN] + ['launcher'])
    plan, own = secure_plan(PLAN, ks)
    assert [n.name for n in plan] == [n.name for n in PLAN]
    for before, after in zip(PLAN, plan, strict=True):
        assert after.env == {**before.env, 'ROS_SECURITY_KEYSTORE': str(ks.resolve()),
                             'ROS_SECURITY_ENABLE': 'true', 'ROS_SECURITY_STRATEGY': 'Enforce',
                             ENCLAVE_ENV: f'/teleop/{before.name}'}
    assert own[ENCLAVE_ENV] == '/teleop/launcher'


def test_without_a_keystore_the_plan_is_unchanged() -> None:
    plan, own = secure_plan(PLAN, None)
    assert plan == PLAN
    assert own == {}


def test_a_missing_enclave_is_named_before_anything_starts(tmp_path: Path) -> None:
    names = [n.name for n in PLAN]
    ks = _keystore(tmp_path / 'ks', [*names[1:], 'launcher'])
    with pytest.raises(KeystoreError, match=rf'lacks the enclave\(s\) /teleop/{names[0]};'
                                            r'.*ros2 security create_enclave'):
        secure_run(ks, names)
    with pytest.raises(KeystoreError, match='is not a directory'):
        secure_run(tmp_path / 'nope', names)


def test_the_launcher_refuses_an_incomplete_keystore_with_exit_2(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = cli.main(['--config', str(CONFIG), '--gains', 'low', '--duration', '1',
                     '--keystore', str(tmp_path / 'empty')])
    assert code == cli.EXIT_CONFIG
    assert 'keystore' in capsys.readouterr().err
