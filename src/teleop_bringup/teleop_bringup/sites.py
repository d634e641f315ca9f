"""Sites of a run: which host runs which nodes, how the hosts discover each other.

A run is one site (``all``: every node on this host) or two, ``master`` (master, operator) and
``slave`` (slave), each started by its own ``teleop-launch --site``. The channel runs at the site
``--channel-at`` names (default :data:`DEFAULT_CHANNEL_AT`) and the recorder at the coordinating
site. Standard library only: the command line checks these before anything heavy is loaded.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

__all__ = ['DEFAULT_CHANNEL_AT', 'DEFAULT_CLOCK_BOUND_MS', 'DEFAULT_SERVER_PORT', 'DISCOVERY',
           'ROLE_SITES', 'SITES', 'SITE_ALL', 'SITE_CHOICES', 'SiteOptionError', 'SiteRun',
           'check_site_options', 'default_discovery', 'other_site', 'parse_peers',
           'site_domain', 'site_of']

SITE_ALL = 'all'
SITES = ('master', 'slave')
SITE_CHOICES = (SITE_ALL, *SITES)
DEFAULT_CHANNEL_AT = 'master'
"""The channel runs beside the master by default: then each direction crosses the network once,
and the coordinator (usually the operator's station) holds channel, recorder and operator."""
DISCOVERY = ('localhost', 'subnet', 'server')
DEFAULT_SERVER_PORT = 11811
"""UDP port of the Fast DDS discovery server (its own default)."""
DEFAULT_CLOCK_BOUND_MS = 5.0
"""Largest clock offset between the sites a run starts with, ms: an offset goes one for one
into the delay of each stream stamped at the other site."""

ROLE_SITES = {'master': 'master', 'operator': 'master', 'master_arm': 'master',
              'slave': 'slave', 'slave_arm': 'slave'}
"""Site of each node that always runs beside its side; the channel and the recorder move."""

_HOST = re.compile(r'^[A-Za-z0-9._:\[\]-]+$')


class SiteOptionError(ValueError):
    """A combination of site, discovery and peer options that cannot work."""


@dataclass(frozen=True)
class SiteRun:
    """Where this launcher's nodes run and how it finds the other site."""

    site: str = SITE_ALL
    channel_at: str = DEFAULT_CHANNEL_AT
    coordinator: bool = True
    """Whether this launcher runs the gate, picks the start time and writes the report."""
    discovery: str = 'localhost'
    peers: tuple[str, ...] = ()

    @property
    def recorder_at(self) -> str:
        """The coordinating site (the recorder runs there)."""
        if self.site == SITE_ALL:
            return DEFAULT_CHANNEL_AT
        return self.site if self.coordinator else other_site(self.site)

    @property
    def split(self) -> bool:
        """Whether the run spans two launchers."""
        return self.site != SITE_ALL


def other_site(site: str) -> str:
    """The other one of :data:`SITES`."""
    return SITES[1 - SITES.index(site)]


def site_of(name: str, channel_at: str, recorder_at: str) -> str:
    """The site that runs node ``name``."""
    if name == 'channel':
        return channel_at
    if name == 'recorder':
        return recorder_at
    return ROLE_SITES[name]


def default_discovery(site: str) -> str:
    """``localhost`` on one host, ``subnet`` for a site (localhost cannot reach the other)."""
    return 'localhost' if site == SITE_ALL else 'subnet'


def parse_peers(text: str | None) -> tuple[str, ...]:
    """``HOST[,HOST...]`` as a tuple.

    :raises SiteOptionError: an empty entry or one that is no host name or address.
    """
    if text is None:
        return ()
    peers = tuple(p.strip() for p in text.split(','))
    for peer in peers:
        if not _HOST.match(peer):
            raise SiteOptionError(f'--peers {text!r}: {peer!r} is not a host name or address')
    return peers


def check_site_options(site: str, discovery: str, peers: tuple[str, ...], coordinator: bool,
                       clock_options: bool) -> None:
    """Refuse the combinations that cannot work, each with what to do instead.

    :param clock_options: whether a clock-offset option was given.
    :raises SiteOptionError: one of them.
    """
    if site == SITE_ALL:
        if coordinator:
            raise SiteOptionError('--coordinator is for --site master|slave (a --site all run '
                                  'coordinates itself)')
        if clock_options:
            raise SiteOptionError('--max-clock-offset/--allow-clock-offset are for two sites '
                                  '(--site master|slave with --coordinator)')
    else:
        if discovery == 'localhost':
            raise SiteOptionError(f'--discovery localhost cannot reach the other site: use '
                                  f'subnet (the default for --site {site}) or server')
        if clock_options and not coordinator:
            raise SiteOptionError('--max-clock-offset/--allow-clock-offset belong to the '
                                  'coordinator, which measures the offset')
        if discovery == 'server' and not coordinator and len(peers) != 1:
            raise SiteOptionError('--discovery server needs --peers HOST: the coordinator\'s '
                                  'host, which runs the discovery server')
    if peers and discovery == 'localhost':
        raise SiteOptionError('--peers needs --discovery subnet or server')
    if discovery == 'server' and coordinator and peers:
        raise SiteOptionError('--peers with --discovery server names the coordinator\'s host, '
                              'for the other site: the coordinator runs the server itself')


def site_domain(given: int | None, environ: Mapping[str, str], site: str,
                pick: int) -> int:
    """``ROS_DOMAIN_ID`` of a run.

    ``--domain-id``, else for a site the caller's ``ROS_DOMAIN_ID`` (else 0, the ROS default:
    both sites must agree), else for ``all`` the random ``pick`` (an isolated run).

    :raises SiteOptionError: out of 0..232 (the range ROS allows on Linux).
    """
    if given is None and site != SITE_ALL:
        raw = environ.get('ROS_DOMAIN_ID', '0') or '0'
        try:
            given = int(raw)
        except ValueError as exc:
            raise SiteOptionError(f'ROS_DOMAIN_ID={raw!r} is not a number') from exc
    domain = pick if given is None else given
    if not 0 <= domain <= 232:
        raise SiteOptionError(f'domain id {domain} is out of range: must be >= 0 and <= 232')
    return domain
