"""The DDS environment of the nodes of a run: discovery, builtin transport, XML profile.

rmw_fastrtps (ROS 2 Jazzy) reads these variables when a node creates its participant. Under
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` it replaces the builtin transports with its own
(shared memory plus UDP on localhost) whatever ``FASTDDS_BUILTIN_TRANSPORTS`` says, so choosing
a transport also widens the range to ``SUBNET``.

Discovery (:class:`Discovery`): ``localhost`` (this host only), ``subnet`` (multicast on the
subnet plus the unicast ``ROS_STATIC_PEERS``) or ``server`` (a Fast DDS discovery server,
``ROS_DISCOVERY_SERVER``; Fast DDS turns every participant into its client). Precedence: an
option beats the environment; of the environment only what ROS itself documents is kept: the
caller's ``ROS_AUTOMATIC_DISCOVERY_RANGE`` when ``--discovery`` was not given (one host), and the
caller's ``ROS_STATIC_PEERS`` under ``subnet`` without ``--peers``. The variables of the other
modes are removed, so that a stale one cannot join the run to another graph.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from teleop_bringup.dds_profile import PROFILE_ENV

__all__ = ['DEFAULT_TRANSPORT', 'DOMAIN_ENV', 'PEERS_ENV', 'RANGE_ENV', 'SERVER_ENV',
           'SUPER_CLIENT_ENV', 'TRANSPORTS', 'TRANSPORT_ENV', 'DdsEnvironment', 'Discovery',
           'DiscoveryError', 'TransportError', 'dds_environment', 'launcher_environment']

RANGE_ENV = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
PEERS_ENV = 'ROS_STATIC_PEERS'
SERVER_ENV = 'ROS_DISCOVERY_SERVER'
SUPER_CLIENT_ENV = 'ROS_SUPER_CLIENT'
"""Fast DDS: a discovery-server client that learns every endpoint (the launcher's probe needs
them all to see that each topic is connected; a plain client learns only its own matches)."""
TRANSPORT_ENV = 'FASTDDS_BUILTIN_TRANSPORTS'
DOMAIN_ENV = 'ROS_DOMAIN_ID'
DEFAULT_TRANSPORT = 'default'
TRANSPORTS = (DEFAULT_TRANSPORT, 'UDPv4', 'SHM')
"""'default': what rmw_fastrtps picks; the others are Fast DDS builtin transport names."""


class TransportError(ValueError):
    """The transport is not one of :data:`TRANSPORTS`."""


class DiscoveryError(ValueError):
    """The discovery mode is not one of localhost, subnet, server."""


@dataclass(frozen=True)
class DdsEnvironment:
    """Variables to set in (and to remove from) the environment every node inherits."""

    values: dict[str, str]
    unset: tuple[str, ...] = ()
    notes: list[str] = field(default_factory=list)
    """What was changed from the caller's environment, for the user."""


@dataclass(frozen=True)
class Discovery:
    """How the participants find each other."""

    mode: str = 'localhost'
    """'localhost', 'subnet' or 'server' (:data:`teleop_bringup.sites.DISCOVERY`)."""
    peers: tuple[str, ...] = ()
    """subnet: the static peers; server: ``HOST:PORT`` of the discovery server."""
    explicit: bool = False
    """Whether the user chose the mode (else localhost keeps the caller's range)."""


def dds_environment(transport: str, profile: Path | None, environ: Mapping[str, str],
                    discovery: Discovery | None = None) -> DdsEnvironment:
    """The DDS variables of the nodes, given the caller's environment ``environ``.

    :param transport: one of :data:`TRANSPORTS`.
    :param profile: Fast DDS XML profile of every node; None: Fast DDS defaults (the variable
        is removed, so that a profile of the caller's environment does not apply either).
    :param discovery: how the participants find each other (default: this host only).
    :raises TransportError: unknown transport.
    :raises DiscoveryError: unknown discovery mode.
    """
    if transport not in TRANSPORTS:
        raise TransportError(f'transport {transport!r} is not one of {", ".join(TRANSPORTS)}')
    discovery = discovery or Discovery()
    values, unset = _discovery_values(discovery, environ)
    notes: list[str] = []
    if transport != DEFAULT_TRANSPORT:
        # Unset means SUBNET to rmw_fastrtps: only a range the caller or --discovery chose counts.
        implied = discovery.mode == 'localhost' and not discovery.explicit
        was = environ.get(RANGE_ENV, 'SUBNET') if implied else values[RANGE_ENV]
        if was != 'SUBNET':
            notes.append(f'--transport {transport} needs {RANGE_ENV}=SUBNET (was {was}); '
                         'using SUBNET')
        values[RANGE_ENV] = 'SUBNET'
        values[TRANSPORT_ENV] = transport
    notes += [f'{name} of the environment does not apply to --discovery {discovery.mode}; '
              'removed' for name in unset if name in environ]
    if profile is None:
        unset.append(PROFILE_ENV)
    else:
        values[PROFILE_ENV] = str(profile)
    return DdsEnvironment(values, tuple(unset), notes)


def _discovery_values(discovery: Discovery,
                      environ: Mapping[str, str]) -> tuple[dict[str, str], list[str]]:
    """Variables to set and to remove for ``discovery`` (see the module's precedence)."""
    if discovery.mode == 'localhost':
        keep = environ.get(RANGE_ENV, 'LOCALHOST') if not discovery.explicit else 'LOCALHOST'
        return {RANGE_ENV: keep}, [PEERS_ENV, SERVER_ENV, SUPER_CLIENT_ENV]
    if discovery.mode == 'subnet':
        values = {RANGE_ENV: 'SUBNET'}
        peers = ';'.join(discovery.peers) or environ.get(PEERS_ENV, '')
        if peers:
            values[PEERS_ENV] = peers
        return values, [SERVER_ENV, SUPER_CLIENT_ENV]
    if discovery.mode == 'server':
        return ({RANGE_ENV: 'SUBNET', SERVER_ENV: ';'.join(discovery.peers)},
                [PEERS_ENV, SUPER_CLIENT_ENV])
    raise DiscoveryError(f'discovery {discovery.mode!r} is not one of localhost, subnet, server')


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
