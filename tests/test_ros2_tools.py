"""The workspace under the real ROS 2 tools: ``colcon build``, ``ros2 pkg``, ``ros2 launch``.

Needs ``colcon`` (colcon-core, colcon-ros) and ``ros2`` (ros2cli, ros2pkg, ros2run, ros2launch,
launch, launch_ros), which PyPI does not have and this project's venv does not hold: give a
venv that has them with ``TELEOP_ROS2_VENV=/path/to/venv`` (its ``bin/`` must have ``colcon``
and ``ros2``), or put them on ``PATH``; otherwise every test here is skipped with the reason.
docs/testing.md says how to make such a venv.

The workspace is built into a temporary directory (``src/`` is only read), the install's
``setup.sh`` is sourced, and every command runs with that environment: the installed packages,
not this checkout's sources (``PYTHONPATH`` is dropped).
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.ros_harness import Proc
from tests.test_workspace import PACKAGES, ROOT, _console_scripts

pytestmark = [pytest.mark.ros, pytest.mark.slow]

VENV_ENV = 'TELEOP_ROS2_VENV'
DOMAIN_ID = 60
"""Of this module's ``ros2 launch`` runs (the other DDS tests use 40-59)."""
DOCUMENTED = {
    ('teleop_master', 'master'), ('teleop_master', 'operator'), ('teleop_master', 'arm_sim'),
    ('teleop_slave', 'slave'), ('teleop_slave', 'arm_sim'), ('teleop_channel', 'channel'),
    ('teleop_recorder', 'recorder'), ('teleop_lmi', 'teleop-lmi'),
    ('teleop_core', 'teleop-sim'), ('teleop_core', 'teleop-report'),
    ('teleop_bringup', 'teleop-launch'),
}
"""The executables the README and docs/running.md run with ``ros2 run <package> <exe>``."""
NODES = ('recorder', 'channel', 'slave', 'master', 'operator')
"""What the launch file starts with its defaults (arm:=sim, site:=all)."""


def _tools() -> Path:
    """The ``bin/`` directory with ``colcon`` and ``ros2``; skips when there is none."""
    venv = os.environ.get(VENV_ENV)
    if venv:
        bin_dir = Path(venv) / 'bin'
        missing = [t for t in ('colcon', 'ros2') if not (bin_dir / t).is_file()]
        if missing:
            pytest.fail(f'{VENV_ENV}={venv}: no {" or ".join(missing)} in {bin_dir}')
        return bin_dir
    found = {t: shutil.which(t) for t in ('colcon', 'ros2')}
    missing = [t for t, path in found.items() if path is None]
    if missing:
        pytest.skip(f'no {" or ".join(missing)} on PATH and {VENV_ENV} not set '
                    '(docs/testing.md: a venv with colcon, ros2cli, launch and launch_ros)')
    colcon, ros2 = (Path(str(found[t])).parent for t in ('colcon', 'ros2'))
    if colcon != ros2:
        pytest.skip(f'colcon ({colcon}) and ros2 ({ros2}) are not in one bin/: set {VENV_ENV}')
    return colcon


@dataclass(frozen=True)
class Install:
    """A colcon install of the workspace and the environment of its sourced ``setup.sh``."""

    base: Path
    bin_dir: Path
    env: dict[str, str]

    def ros2(self, *args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
        """Run ``ros2 args`` in the install's environment; stdout and stderr as text."""
        return subprocess.run([str(self.bin_dir / 'ros2'), *args], env=self.env, cwd=self.base,
                              capture_output=True, text=True, timeout=timeout, check=False)


def _sourced(setup: Path, env: dict[str, str]) -> dict[str, str]:
    """The environment after ``. setup`` in ``sh``."""
    out = subprocess.run(['sh', '-c', '. "$1" && env -0', 'sh', str(setup)], env=env,
                         capture_output=True, check=True, timeout=60).stdout
    return dict(item.split('=', 1) for item in out.decode().split('\0') if '=' in item)


@pytest.fixture(scope='module')
def install(tmp_path_factory: pytest.TempPathFactory) -> Install:
    """``colcon build`` of ``src/`` into a temporary directory, once for the module."""
    bin_dir = _tools()
    base = tmp_path_factory.mktemp('colcon')
    env = {k: v for k, v in os.environ.items() if k not in ('PYTHONPATH', 'NUMBA_CACHE_DIR')}
    env['PATH'] = f'{bin_dir}{os.pathsep}{env.get("PATH", "")}'
    env['ROS_LOG_DIR'] = str(base / 'ros_log')
    # The kernel cache is keyed on the installed sources' paths: keep this install's with it
    # (cold, so the first launch compiles the kernels before it fixes the start time).
    env['XDG_CACHE_HOME'] = str(base / 'cache')
    build = subprocess.run(
        [str(bin_dir / 'colcon'), 'build', '--base-paths', str(ROOT / 'src'),
         '--build-base', str(base / 'build'), '--install-base', str(base / 'install')],
        env=env, cwd=base, capture_output=True, text=True, timeout=900, check=False)
    assert build.returncode == 0, build.stdout[-4000:] + build.stderr[-4000:]
    assert f'Summary: {len(PACKAGES)} packages finished' in build.stdout, build.stdout[-4000:]
    return Install(base, bin_dir, _sourced(base / 'install' / 'setup.sh', env))


def test_every_executable_is_listed_under_its_package(install: Install) -> None:
    """``ros2 pkg executables``: the console scripts of each setup.py, the documented ones."""
    res = install.ros2('pkg', 'executables')
    assert res.returncode == 0, res.stdout + res.stderr
    listed = {tuple(line.split()) for line in res.stdout.splitlines()
              if line.startswith('teleop_')}
    in_setup = {(pkg, exe) for pkg in PACKAGES for exe in _console_scripts(pkg)}
    assert listed == in_setup, res.stdout
    assert listed >= DOCUMENTED, res.stdout


def test_the_configuration_and_the_launch_file_are_installed(install: Install) -> None:
    """``teleop_bringup``'s share/ holds the launch file and a copy of ``config/``."""
    res = install.ros2('pkg', 'prefix', '--share', 'teleop_bringup')
    assert res.returncode == 0, res.stdout + res.stderr
    share = Path(res.stdout.strip())
    assert share.is_relative_to(install.base / 'install'), share
    assert (share / 'launch' / 'teleop.launch.py').is_file()
    for name in ('teleop.yaml', 'fastdds.xml', 'sros2/teleop_sim.policy.xml',
                 'sros2/teleop_driver.policy.xml'):
        assert (share / 'config' / name).read_bytes() == (ROOT / 'config' / name).read_bytes()


@contextmanager
def _launch(install: Install, log: Path, *args: str) -> Iterator[Proc]:
    """``ros2 launch teleop_bringup teleop.launch.py args`` in its own process group.

    Whatever is left of the group (the launch and its nodes) is killed on exit.
    """
    env = dict(install.env, ROS_DOMAIN_ID=str(DOMAIN_ID))
    launch = Proc('ros2 launch', [str(install.bin_dir / 'ros2'), 'launch', 'teleop_bringup',
                                  'teleop.launch.py', *args], log)
    try:
        launch.start(env)
        yield launch
    finally:
        if launch.running():
            launch.kill(5.0)


def _finished_cleanly(out: str, nodes: tuple[str, ...]) -> list[str]:
    """The nodes of ``nodes`` that the launch did not see finish cleanly."""
    return [n for n in nodes if not re.search(rf'\[{n}-\d+\]: process has finished cleanly', out)]


def test_the_launch_runs_the_scenario_and_ends_with_it(install: Install, tmp_path: Path) -> None:
    """The five nodes run the scenario into a bag; the launch ends when the scenario has."""
    startup, duration = 8.0, 2.0  # the five node processes start in about 5 s on two cores
    bag = tmp_path / 'bag'
    t0 = time.monotonic()
    with _launch(install, tmp_path / 'launch.log', f'startup:={startup}',
                 f'duration:={duration}', f'bag:={bag}') as launch:
        code = launch.wait(600.0)  # a cold kernel compile first
        out = launch.output()
    elapsed = time.monotonic() - t0
    assert code == 0, out
    assert elapsed >= startup + duration, out  # ended by the scenario, not before
    assert 'process has died' not in out, out
    for side in ('master', 'slave'):  # built before the start time
        assert re.search(rf'\[{side}\]: {side} side, .*, start in \d', out), out
    assert not _finished_cleanly(out, NODES), out
    res = install.ros2('run', 'teleop_core', 'teleop-report', 'metrics', str(bag))
    assert res.returncode == 0, res.stdout + res.stderr
    assert 'ros2 launch' in res.stdout, res.stdout  # the run's source, recorded in the bag
    paired = re.search(r'paired samples\s+(\d+)', res.stdout)
    assert paired is not None, res.stdout
    assert int(paired.group(1)) >= 0.9 * duration * 1000, res.stdout  # 1 kHz over the scenario


def test_the_launch_shuts_down_when_a_node_dies(install: Install, tmp_path: Path) -> None:
    """A killed channel ends the whole launch long before its 60 s scenario would."""
    with _launch(install, tmp_path / 'launch.log', 'startup:=8.0', 'duration:=60.0',
                 f'bag:={tmp_path / "bag"}') as launch:
        for side in ('master', 'slave'):
            launch.wait_for_output(f'[{side}]: {side} side', 600.0)
        started = re.search(r'\[channel-\d+\]: process started with pid \[(\d+)\]',
                            launch.output())
        assert started is not None, launch.output()
        os.kill(int(started.group(1)), signal.SIGKILL)
        code = launch.wait(30.0)
        out = launch.output()
    assert code is not None, out
    assert re.search(r'\[channel-\d+\]: process has died .*exit code -9', out), out
    assert not _finished_cleanly(out, tuple(n for n in NODES if n != 'channel')), out
