"""Running with an SROS2 keystore: the security variables of every process and its enclave.

``teleop-launch --keystore DIR`` (and ``keystore:=DIR`` of the launch file) gives every node
``ROS_SECURITY_KEYSTORE=DIR``, ``ROS_SECURITY_ENABLE=true``, ``ROS_SECURITY_STRATEGY=Enforce`` and
its own enclave (``ROS_SECURITY_ENCLAVE_OVERRIDE=/teleop/<node>``, the enclaves of the policies in
``config/sros2/``); the launcher's own participants use ``/teleop/launcher``. The keystore is
checked before anything starts: every enclave of the run must be there
(``ros2 security create_enclave DIR /teleop/<node>``). Enforcement needs a Fast DDS built with
the security plugins; the PyPI build has none, and every participant then fails at creation
(docs/security.md).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from teleop_bringup.plan import PlannedNode
from teleop_bringup.security import enclave_of

__all__ = ['ENCLAVE_ENV', 'KeystoreError', 'SecureRun', 'secure_plan', 'secure_run']

ENCLAVE_ENV = 'ROS_SECURITY_ENCLAVE_OVERRIDE'
"""The variable rcl reads for a process's enclave, above any ``--enclave`` argument."""
LAUNCHER = 'launcher'
"""The launcher's own enclave name (its discovery probe and site link)."""


class KeystoreError(ValueError):
    """The keystore directory is missing or lacks an enclave of the run."""


@dataclass(frozen=True)
class SecureRun:
    """The security variables of every process, and each process's enclave."""

    common: dict[str, str]
    enclaves: dict[str, str]
    """Node name (and ``launcher``) -> its ``ROS_SECURITY_ENCLAVE_OVERRIDE`` value."""

    def env_of(self, name: str) -> dict[str, str]:
        """All the security variables of process ``name``."""
        return {**self.common, ENCLAVE_ENV: self.enclaves[name]}


def secure_run(keystore: str | Path, nodes: Iterable[str]) -> SecureRun:
    """The security environment of a run of ``nodes`` with ``keystore``.

    :raises KeystoreError: the keystore is not a directory, or an enclave is missing (the
        message names each missing one and how to create it).
    """
    root = Path(keystore).resolve()
    if not root.is_dir():
        raise KeystoreError(f'keystore {keystore} is not a directory')
    enclaves = {name: enclave_of(name) for name in (*nodes, LAUNCHER)}
    missing = [e for e in enclaves.values() if not (root / 'enclaves' / e.lstrip('/')).is_dir()]
    if missing:
        raise KeystoreError(
            f"keystore {root} lacks the enclave(s) {', '.join(missing)}; create each with "
            f'`ros2 security create_enclave {root} <enclave>`')
    common = {'ROS_SECURITY_KEYSTORE': str(root), 'ROS_SECURITY_ENABLE': 'true',
              'ROS_SECURITY_STRATEGY': 'Enforce'}
    return SecureRun(common, enclaves)


def secure_plan(plan: Sequence[PlannedNode], keystore: str | Path | None
                ) -> tuple[list[PlannedNode], dict[str, str]]:
    """The plan with each node's security variables, and the launcher's own (none: no keystore).

    What ``teleop-launch --keystore`` and the launch file's ``keystore:=`` both apply.

    :raises KeystoreError: see :func:`secure_run`.
    """
    if not keystore:
        return list(plan), {}
    run = secure_run(keystore, [n.name for n in plan])
    nodes = [dataclasses.replace(n, env={**n.env, **run.env_of(n.name)}) for n in plan]
    return nodes, run.env_of(LAUNCHER)
