"""The kernels' compile cache is keyed on the sources of the whole package."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from teleop_core._jit import PACKAGE_DIR, kernel_cache_dir


def test_any_change_to_a_source_of_the_package_moves_the_cache(tmp_path: Path) -> None:
    """A change to controller.py must not leave sim.py's cached loop (which inlines it) in use."""
    pkg = tmp_path / 'pkg'
    shutil.copytree(PACKAGE_DIR, pkg, ignore=shutil.ignore_patterns('__pycache__'))
    root = tmp_path / 'cache'
    first = kernel_cache_dir(pkg, root)
    assert first == kernel_cache_dir(pkg, root)  # same sources, same place
    assert first.parent == root / 'teleop' / 'numba'
    with (pkg / 'controller.py').open('a') as f:
        f.write('\n# changed\n')
    assert kernel_cache_dir(pkg, root) != first


def test_a_cache_directory_the_user_set_is_kept(tmp_path: Path) -> None:
    code = 'import teleop_core._jit, numba; print(numba.config.CACHE_DIR)'
    env = {**os.environ, 'NUMBA_CACHE_DIR': str(tmp_path)}
    env.pop('TELEOP_NO_JIT', None)
    out = subprocess.run([sys.executable, '-c', code], env=env, check=True, capture_output=True,
                         text=True).stdout.strip()
    assert out == str(tmp_path)
