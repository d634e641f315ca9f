"""The Fast DDS discovery server of the wheels: found, and startable with its libraries."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

from teleop_bringup.discovery_server import SERVER_BINARY, server_address, server_process


def test_the_server_runs_from_a_bare_environment(tmp_path: Path) -> None:
    """Its RPATH points nowhere in a venv: without the library path it would not load."""
    bare = {k: v for k, v in os.environ.items() if k != 'LD_LIBRARY_PATH'}
    proc, env = server_process(11811, tmp_path, bare)
    assert Path(proc.argv[0]).name == SERVER_BINARY
    assert proc.argv[1:] == ['-i', '0', '-p', '11811']
    assert proc.log == tmp_path / 'discovery_server.log'
    helped = subprocess.run([proc.argv[0], '-h'], env=env, capture_output=True, text=True,
                            timeout=30, check=False)
    assert helped.returncode == 0, helped.stderr
    assert 'Server-Client discovery' in helped.stdout
    unhelped = subprocess.run([proc.argv[0], '-h'], env=bare, capture_output=True, text=True,
                              timeout=30, check=False)
    assert unhelped.returncode != 0
    assert 'error while loading shared libraries' in unhelped.stderr


def test_address_of_server_zero() -> None:
    assert server_address('10.0.0.1', 11811) == '10.0.0.1:11811'
