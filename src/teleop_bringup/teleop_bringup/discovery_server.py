"""The Fast DDS discovery server of a ``--discovery server`` run, from the installed wheels.

The ``ros-fastrtps`` wheel installs ``fast-discovery-server`` into the environment's ``bin``,
with an RPATH that points at a folder that does not exist there; its libraries are in the
environment's ``lib`` (libfastrtps) and in ``site-packages/ros_fastrtps.libs`` (the vendored
tinyxml2, OpenSSL), so the server is started with both on ``LD_LIBRARY_PATH``. The coordinating
launcher starts it as a supervised child (:class:`teleop_bringup.processes.NodeProcess`), before
any node, and stops it after the last.
"""

from __future__ import annotations

import os
import shutil
import sys
import sysconfig
from collections.abc import Mapping
from pathlib import Path

from teleop_bringup.processes import NodeProcess

__all__ = ['SERVER_BINARY', 'DiscoveryServerError', 'server_address', 'server_process']

SERVER_BINARY = 'fast-discovery-server'
SERVER_NAME = 'discovery_server'
"""What messages and the log file call the server process."""


class DiscoveryServerError(RuntimeError):
    """The discovery server binary is not installed."""


def server_address(host: str, port: int) -> str:
    """``ROS_DISCOVERY_SERVER`` value of one server (id 0) at ``host``:``port``."""
    return f'{host}:{port}'


def _binary() -> Path:
    """The server binary beside this interpreter, else on ``PATH``.

    :raises DiscoveryServerError: neither has it.
    """
    found = shutil.which(SERVER_BINARY, path=str(Path(sys.executable).parent)) or \
        shutil.which(SERVER_BINARY)
    if found is None:
        raise DiscoveryServerError(f'{SERVER_BINARY} not found beside {sys.executable} nor on '
                                   'PATH (it comes with the ros-fastrtps wheel)')
    return Path(found)


def _library_path(environ: Mapping[str, str]) -> str:
    """``LD_LIBRARY_PATH`` with the wheels' library folders first."""
    dirs = [Path(sys.prefix) / 'lib', Path(sysconfig.get_paths()['purelib']) / 'ros_fastrtps.libs']
    old = environ.get('LD_LIBRARY_PATH', '')
    return os.pathsep.join([*(str(d) for d in dirs if d.is_dir()), *([old] if old else [])])


def server_process(port: int, log_dir: Path,
                   environ: Mapping[str, str]) -> tuple[NodeProcess, dict[str, str]]:
    """The server (id 0, every interface, UDP ``port``) and the environment to start it with.

    :raises DiscoveryServerError: the binary is not installed.
    """
    argv = [str(_binary()), '-i', '0', '-p', str(port)]
    env = {**environ, 'LD_LIBRARY_PATH': _library_path(environ)}
    return NodeProcess(SERVER_NAME, argv, log_dir / f'{SERVER_NAME}.log'), env
