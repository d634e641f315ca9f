"""The DDS environment of the nodes of a run: discovery range, builtin transport, XML profile.

rmw_fastrtps (ROS 2 Jazzy) reads these variables when a node creates its participant. Under
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` it replaces the builtin transports with its own
(shared memory plus UDP on localhost) whatever ``FASTDDS_BUILTIN_TRANSPORTS`` says, so choosing
a transport also widens the range to ``SUBNET``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from teleop_bringup.dds_profile import PROFILE_ENV

__all__ = ['DEFAULT_TRANSPORT', 'DOMAIN_ENV', 'RANGE_ENV', 'TRANSPORTS', 'TRANSPORT_ENV',
           'DdsEnvironment', 'TransportError', 'dds_environment', 'launcher_environment']

RANGE_ENV = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
TRANSPORT_ENV = 'FASTDDS_BUILTIN_TRANSPORTS'
DOMAIN_ENV = 'ROS_DOMAIN_ID'
DEFAULT_TRANSPORT = 'default'
TRANSPORTS = (DEFAULT_TRANSPORT, 'UDPv4', 'SHM')
"""'default': what rmw_fastrtps picks; the others are Fast DDS builtin transport names."""


class TransportError(ValueError):
    """The transport is not one of :data:`TRANSPORTS`."""


@dataclass(frozen=True)
class DdsEnvironment:
    """Variables to set in (and to remove from) the environment every node inherits."""

    values: dict[str, str]
    unset: tuple[str, ...] = ()
    notes: list[str] = field(default_factory=list)
    """What was changed from the caller's environment, for the user."""


def dds_environment(transport: str, profile: Path | None,
                    environ: Mapping[str, str]) -> DdsEnvironment:
    """The DDS variables of the nodes, given the caller's environment ``environ``.

    :param transport: one of :data:`TRANSPORTS`.
    :param profile: Fast DDS XML profile of every node; None: Fast DDS defaults (the variable
        is removed, so that a profile of the caller's environment does not apply either).
    :raises TransportError: unknown transport.
    """
    if transport not in TRANSPORTS:
        raise TransportError(f'transport {transport!r} is not one of {", ".join(TRANSPORTS)}')
    values: dict[str, str] = {}
    notes: list[str] = []
    if transport == DEFAULT_TRANSPORT:
        values[RANGE_ENV] = environ.get(RANGE_ENV, 'LOCALHOST')  # the caller's range, if any
    else:
        was = environ.get(RANGE_ENV, 'SUBNET')
        if was != 'SUBNET':
            notes.append(f'--transport {transport} needs {RANGE_ENV}=SUBNET (was {was}); '
                         'using SUBNET')
        values[RANGE_ENV] = 'SUBNET'
        values[TRANSPORT_ENV] = transport
    if profile is not None:
        values[PROFILE_ENV] = str(profile)
    return DdsEnvironment(values, () if profile is not None else (PROFILE_ENV,), notes)


def launcher_environment(environ: Mapping[str, str], domain_id: int, dds: DdsEnvironment,
                         python_dirs: Sequence[Path] = ()) -> dict[str, str]:
    """The environment ``teleop-launch`` gives every node (before its per-node variables).

    The caller's environment with an isolated ``ROS_DOMAIN_ID``, the DDS variables, and
    ``python_dirs`` first on ``PYTHONPATH`` (the packages of a source checkout).
    """
    env = {k: v for k, v in environ.items() if k not in dds.unset}
    env.update(dds.values)
    env[DOMAIN_ENV] = str(domain_id)
    if python_dirs:
        env['PYTHONPATH'] = os.pathsep.join([*map(str, python_dirs),
                                             environ.get('PYTHONPATH', '')])
    return env
