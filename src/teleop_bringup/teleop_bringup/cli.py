"""Certify the delays, start every node as its own process, run, stop in order, report.

The command line of ``teleop-launch`` (:mod:`teleop_bringup.launcher` is its entry point):
the argument parser, the exit codes and :func:`main`, which calls the steps of
:mod:`teleop_bringup.steps` in order. Only the standard library is imported before the
arguments are parsed, so ``--help`` and usage errors answer at once.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
from collections.abc import Sequence

from teleop_bringup.dds_env import DEFAULT_TRANSPORT, TRANSPORTS
from teleop_bringup.dds_profile import PROFILE_ENV
from teleop_bringup.sites import (
    DEFAULT_CHANNEL_AT,
    DEFAULT_CLOCK_BOUND_MS,
    DEFAULT_SERVER_PORT,
    DISCOVERY,
    SITE_ALL,
    SITE_CHOICES,
    SITES,
    SiteOptionError,
    check_site_options,
    default_discovery,
    parse_peers,
    site_domain,
)
from teleop_core.schema import GAIN_PRESETS

__all__ = ['DIAGNOSTIC_DEFAULTS', 'EXIT_CONFIG', 'EXIT_DIED', 'EXIT_REFUSED', 'EXIT_SIGNAL',
           'EXIT_STOP', 'build_parser', 'main', 'parse_args']

EXIT_REFUSED = 1
"""The LMI gate did not certify the delays (and ``--force`` was not given)."""
EXIT_CONFIG = 2
"""Bad configuration, DDS profile or bag directory: nothing was started."""
EXIT_DIED = 3
"""A node died, or the start-up failed; the other nodes were stopped."""
EXIT_STOP = 4
"""A node exited with an error at the stop, or the bag gave no metrics."""
EXIT_SIGNAL = 128
"""Stopped by a signal: 128 + its number (130 SIGINT, 143 SIGTERM, 129 SIGHUP), every node
stopped and the bag closed."""

ARM_MODES = ('sim', 'driver')
"""``teleop_runtime.node_schema.ARM_MODES``, written out because that module loads numpy (a test
checks that they agree)."""

DIAGNOSTICS = '--diagnostics'
DIAGNOSTIC_DEFAULTS = {'transport': DEFAULT_TRANSPORT, 'compare': False, 'lead': 1.0,
                       'arm_latency': 0.0}
"""Destination and default of each option that needs ``--diagnostics``."""


def build_parser(show_diagnostics: bool = False) -> argparse.ArgumentParser:
    """The parser; the diagnostics options are listed in ``--help`` only when asked for."""
    epilog = None if show_diagnostics else (f'teleop-launch {DIAGNOSTICS} --help lists the '
                                            'options of measurement runs.')
    p = argparse.ArgumentParser(prog='teleop-launch', description=__doc__.split('\n\n')[0],
                                epilog=epilog)
    p.add_argument('--config', required=True, metavar='FILE',
                   help='ROS 2 parameter file (config/teleop.yaml)')
    p.add_argument('--gains', choices=GAIN_PRESETS, help='gain preset (default: the file\'s)')
    p.add_argument('--duration', type=float, metavar='S',
                   help='run length, s (default: scenario.duration)')
    p.add_argument('--bag', metavar='DIR',
                   help='directory of the new bag (default: a temporary one, removed)')
    p.add_argument('--force', action='store_true',
                   help='start even when the delays are not certified (loud warning, recorded)')
    p.add_argument('--arm', choices=ARM_MODES, default='sim',
                   help="arm backend: built-in model, or 'driver' with one arm_sim per side")
    p.add_argument('--keystore', metavar='DIR',
                   help='SROS2 keystore: every node in its enclave /teleop/<node>, security '
                        'enforced (needs a Fast DDS built with security; docs/security.md)')
    p.add_argument('--set', action='append', metavar='NAME=VALUE',
                   help='override a scenario parameter (repeatable)')
    p.add_argument('--domain-id', type=int, metavar='N',
                   help='ROS_DOMAIN_ID (default: a random one, 1-39, for --site all; for a '
                   'site the ROS_DOMAIN_ID of the environment, else 0: both sites must agree)')
    p.add_argument('--startup-timeout', type=float, default=30.0, metavar='S',
                   help='seconds the nodes may take to start and be discovered')
    p.add_argument('--realtime-priority', type=int, default=10, metavar='PRIO',
                   help='SCHED_RR priority of every node process (0 = normal scheduling, also '
                   'the fallback without the privilege)')
    p.add_argument('--dds-profile', metavar='FILE|none',
                   help=f'Fast DDS XML profile of every node (default: the one named by '
                   f"{PROFILE_ENV}, else fastdds.xml beside --config; 'none': Fast DDS "
                   'defaults)')
    p.add_argument(DIAGNOSTICS, action='store_true',
                   help='measurement run: also watch for host stalls and report them')
    _add_sites(p)
    _add_diagnostics(p, show_diagnostics)
    return p


def _add_sites(p: argparse.ArgumentParser) -> None:
    """Options of a run over two hosts (docs/deployment.md)."""
    group = p.add_argument_group('two sites (one teleop-launch per host)')
    group.add_argument('--site', choices=SITE_CHOICES, default=SITE_ALL,
                       help="which nodes: 'all' on this host (default), or the 'master' site "
                       "(master, operator) or the 'slave' site (slave)")
    group.add_argument('--channel-at', choices=SITES, default=DEFAULT_CHANNEL_AT,
                       help=f'site of the channel, the same at both sites (default '
                       f'{DEFAULT_CHANNEL_AT})')
    group.add_argument('--coordinator', action='store_true',
                       help='this site runs the gate, the recorder and the discovery server, '
                       'picks the common start and writes the report (give it at one site)')
    group.add_argument('--discovery', choices=DISCOVERY,
                       help='localhost (default for --site all; a ROS_AUTOMATIC_DISCOVERY_RANGE '
                       'of the environment is kept then), subnet (default for a site: '
                       'multicast plus ROS_STATIC_PEERS), or server (a Fast DDS discovery '
                       'server at the coordinator). Options beat the environment; variables '
                       'of the other modes are removed')
    group.add_argument('--peers', metavar='HOST[,HOST]',
                       help='subnet: the other hosts, as ROS_STATIC_PEERS (default: '
                       'ROS_STATIC_PEERS of the environment); server: the coordinator\'s host '
                       '(at the other site)')
    group.add_argument('--server-port', type=int, default=DEFAULT_SERVER_PORT, metavar='PORT',
                       help=f'UDP port of the discovery server (default {DEFAULT_SERVER_PORT})')
    group.add_argument('--site-timeout', type=float, default=120.0, metavar='S',
                       help='seconds a site waits for the other one (default 120)')
    group.add_argument('--max-clock-offset', type=float, metavar='MS',
                       help=f'coordinator: refuse to start when the other site\'s clock is '
                       f'further off (default {DEFAULT_CLOCK_BOUND_MS:g} ms)')
    group.add_argument('--allow-clock-offset', action='store_true',
                       help='coordinator: start whatever the clock offset (reported)')


def _add_diagnostics(p: argparse.ArgumentParser, show: bool) -> None:
    """Options of measurement runs: accepted with ``--diagnostics``, listed only with it."""
    group = p.add_argument_group('diagnostics (with --diagnostics)')
    d = DIAGNOSTIC_DEFAULTS

    def shown(text: str) -> str:
        return text if show else argparse.SUPPRESS

    group.add_argument('--transport', choices=TRANSPORTS, default=d['transport'],
                       help=shown("Fast DDS builtin transport of the nodes ('default': what "
                                  'rmw_fastrtps picks; UDPv4 or SHM also set '
                                  'ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET)'))
    group.add_argument('--compare', action='store_true',
                       help=shown('also run the offline simulator on the same scenario and '
                                  'compare the mean |e1|'))
    group.add_argument('--lead', type=float, default=d['lead'], metavar='S',
                       help=shown('seconds between the start command and the scenario start '
                                  f"(default {d['lead']:g})"))
    group.add_argument('--arm-latency', type=float, default=d['arm_latency'], metavar='S',
                       help=shown('extra command latency of the arm_sim nodes (--arm driver)'))


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Parse the command line (exits 2 with a usage message on a bad one)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(show_diagnostics=DIAGNOSTICS in argv)
    args = parser.parse_args(argv)
    if not args.diagnostics:
        given = [name for name, default in DIAGNOSTIC_DEFAULTS.items()
                 if getattr(args, name) != default]
        if given:
            options = ', '.join('--' + name.replace('_', '-') for name in given)
            parser.error(f'{options} needs {DIAGNOSTICS} (an option of measurement runs)')
    try:
        _check_sites(args)
    except SiteOptionError as exc:
        parser.error(str(exc))
    return args


def _check_sites(args: argparse.Namespace) -> None:
    """Resolve the site defaults (discovery, peers, domain) and refuse what cannot work.

    :raises SiteOptionError: a combination that cannot work.
    """
    if args.discovery is None:
        args.discovery_explicit = False
        args.discovery = default_discovery(args.site)
    else:
        args.discovery_explicit = True
    args.peers = parse_peers(args.peers)
    clock = args.max_clock_offset is not None or args.allow_clock_offset
    check_site_options(args.site, args.discovery, args.peers, args.coordinator, clock)
    if args.max_clock_offset is None:
        args.max_clock_offset = DEFAULT_CLOCK_BOUND_MS
    elif not args.max_clock_offset >= 0:
        raise SiteOptionError(f'--max-clock-offset {args.max_clock_offset:g} ms must be >= 0')
    if not 0 < args.server_port < 65536:
        raise SiteOptionError(f'--server-port {args.server_port} must be > 0 and < 65536')
    if args.site != SITE_ALL and not args.coordinator:
        for name in ('bag', 'force', 'compare'):
            if getattr(args, name):
                raise SiteOptionError(f'--{name} belongs to the coordinator (it runs the gate '
                                      'and the recorder)')
    if args.site != SITE_ALL:
        args.domain_id = site_domain(args.domain_id, os.environ, args.site, 0)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``teleop-launch``; returns the exit code."""
    args = parse_args(argv)
    from teleop_bringup import stop_signals
    from teleop_bringup.supervise import stop_launched

    stop_signals.install()
    try:
        return _checked_launch(args)
    except KeyboardInterrupt as exc:
        return _stopped(getattr(exc, 'signum', signal.SIGINT))
    finally:
        stop_launched()  # a no-op unless a signal broke in between two steps


def _checked_launch(args: argparse.Namespace) -> int:
    """:func:`_launch` with its errors turned into exit codes."""
    # Imported after parsing: a run loads rclpy, numba and cvxpy, --help loads none of them.
    from teleop_bringup.errors import NoMetricsError, NotCertifiedError, OutputExistsError
    from teleop_bringup.keystore import KeystoreError
    from teleop_core.bag import BagError
    from teleop_core.errors import ConfigError
    from teleop_runtime.errors import DdsProfileError

    try:
        return _launch(args)
    except ConfigError as exc:
        print(f'teleop-launch: configuration error: {_one_line(exc)}', file=sys.stderr)
        return EXIT_CONFIG
    except (DdsProfileError, OutputExistsError, KeystoreError) as exc:
        print(f'teleop-launch: {exc}', file=sys.stderr)
        return EXIT_CONFIG
    except NotCertifiedError as exc:
        print(f'teleop-launch: {exc}', file=sys.stderr)
        return EXIT_REFUSED
    except (BagError, NoMetricsError) as exc:
        print(f'teleop-launch: {exc}', file=sys.stderr)
        return EXIT_STOP


def _one_line(exc: Exception) -> str:
    """The message of ``exc`` on one line (a YAML parser's message spans several)."""
    return ' '.join(part.strip() for part in str(exc).splitlines() if part.strip())


def _stopped(signum: int) -> int:
    """Exit code of a run ended by ``signum``, said in one line."""
    with contextlib.suppress(OSError):  # after SIGHUP the terminal may be gone
        print(f'teleop-launch: stopped by {signal.Signals(signum).name}', file=sys.stderr,
              flush=True)
    return EXIT_SIGNAL + signum


def _launch(args: argparse.Namespace) -> int:
    """The steps in order; the exit code of a run that got past :func:`steps.prepare`."""
    from teleop_bringup import steps

    prepared = steps.prepare(args)
    started = steps.start(prepared)
    outcome = steps.run(prepared, started)
    failed = steps.failed_nodes(started, outcome)
    if outcome.died is not None or outcome.failure is not None:
        return EXIT_DIED
    if outcome.stopped_by is not None:
        return _stopped(outcome.stopped_by)
    steps.report(prepared, started, outcome)
    if failed:
        return EXIT_STOP
    steps.clean_up(started)
    return 0
