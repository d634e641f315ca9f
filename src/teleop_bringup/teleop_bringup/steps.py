"""The steps of ``teleop-launch``, each callable on its own: prepare, start, run, report.

:func:`prepare` checks everything that can be checked before a process starts (the
configuration, the DDS profile, the LMI gate, the bag directory); :func:`start` starts the node
processes; :func:`run` supervises them through the scenario and stops them; :func:`report`
prints and stores what the run gave. :mod:`teleop_bringup.cli` calls them in order and turns
their errors into exit codes.
"""

from __future__ import annotations

import argparse
import os
import random
import shutil
import socket
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from teleop_bringup import stop_signals
from teleop_bringup.dds_env import (
    SUPER_CLIENT_ENV,
    DdsEnvironment,
    Discovery,
    dds_environment,
    launcher_environment,
)
from teleop_bringup.dds_profile import resolve_dds_profile
from teleop_bringup.discovery_server import server_address, server_process
from teleop_bringup.errors import NotCertifiedError, OutputExistsError
from teleop_bringup.gate import (
    Gate,
    certify_config,
    driver_command,
    forced_warning,
    run_custom_data,
)
from teleop_bringup.keystore import secure_plan
from teleop_bringup.node_sections import check_node_sections
from teleop_bringup.plan import PlannedNode, PlanOptions, node_plan, ros_args
from teleop_bringup.processes import NodeProcess
from teleop_bringup.run_report import (
    bag_metrics,
    compare_offline,
    host_stalls,
    node_stats,
    print_metrics,
    print_node_stats,
    write_run_report,
)
from teleop_bringup.site_run import SiteTiming, supervise_site
from teleop_bringup.sites import SITE_ALL, SiteRun, other_site
from teleop_bringup.supervise import RunOutcome, start_nodes, stop_nodes, supervise
from teleop_bringup.workspace import package_dirs
from teleop_core.bag import BagError
from teleop_core.config import TeleopConfig, load_config, parse_override
from teleop_core.crash_safe_bag import repair_bag
from teleop_core.errors import ConfigError
from teleop_core.stalls import StallMonitor

__all__ = ['Prepared', 'Started', 'clean_up', 'failed_nodes', 'launcher_plan', 'node_processes',
           'prepare', 'report', 'run', 'start']

SOURCE = 'teleop-launch'
"""What the bag's custom_data names as the tool that started the run."""
MAX_DURATION = 24 * 3600.0
"""Longest run ``teleop-launch`` starts, s. The node statistics keep their first 2^19 events
(about 8.7 min at 1 kHz) and the bag grows by 0.7 MiB/s (measured): a day is far beyond
any experiment here, and a typo such as 1e6 is refused before anything starts."""


@dataclass(frozen=True)
class Prepared:
    """A checked run: its configuration, DDS profile and gate verdict."""

    args: argparse.Namespace
    config: TeleopConfig
    profile: Path | None
    profile_why: str
    gate: Gate | None
    """None at the site that does not coordinate (the coordinator runs the gate)."""
    bag: Path | None
    """The bag directory given (None: a temporary one)."""
    custom_data: list[str]
    overrides: dict[str, Any]
    """The ``--set`` values."""
    site: SiteRun


@dataclass(frozen=True)
class Started:
    """Started node processes, in start order."""

    plan: list[PlannedNode]
    procs: list[NodeProcess]
    domain_id: int
    run_dir: Path
    """Logs and statistics files of the nodes."""
    bag: Path
    monitor: StallMonitor | None
    """The host-stall monitor (with ``--diagnostics``)."""
    server: NodeProcess | None = None
    """The discovery server (``--discovery server``, at the coordinator)."""
    others: tuple[str, ...] = ()
    """The other site's nodes (a two-site run)."""


def prepare(args: argparse.Namespace) -> Prepared:
    """Load the configuration, choose the DDS profile and run the LMI gate.

    Prints the gate's verdict (and the warning of a forced run).

    :raises ConfigError: a configuration value is bad (in ``/**`` or in a node's own section),
        the duration is out of range, or the loop has no equilibrium.
    :raises DdsProfileError: the DDS profile is missing or not a Fast DDS profile.
    :raises NotCertifiedError: the delays are not certified and ``--force`` was not given.
    :raises OutputExistsError: the bag directory exists already.
    """
    _check_duration(args.duration)
    overrides = dict(parse_override(t) for t in args.set or [])
    config = load_config(args.config, gains=args.gains, duration=args.duration,
                         overrides=overrides)
    _check_duration(config.duration)
    check_node_sections(args.config)
    profile, why = resolve_dds_profile(args.dds_profile, args.config, os.environ)
    site = site_run(args)
    bag = Path(args.bag) if args.bag is not None else None
    if not site.coordinator:
        print('LMI gate: run by the coordinating site')
        return Prepared(args, config, profile, why, None, bag, [], overrides, site)
    gate = certify_config(config, arm=args.arm, arm_latency=args.arm_latency,
                          driver_command=driver_command(args.config))
    print(f'LMI gate: {gate.verdict}')
    if not gate.certified:
        if not args.force:
            raise NotCertifiedError('refusing to start: the configured delays are not '
                                    'certified (use --force to run anyway)')
        print('!' * 78 + f'\n{forced_warning(gate)}\n' + '!' * 78, file=sys.stderr)
    if bag is not None and bag.exists():
        raise OutputExistsError(f'bag directory {bag} exists already, not overwriting')
    return Prepared(args, config, profile, why, gate, bag,
                    run_custom_data(config, args.config, gate, profile, SOURCE), overrides, site)


def site_run(args: argparse.Namespace) -> SiteRun:
    """The site of this launcher (``--site all``: every node, coordinating itself)."""
    return SiteRun(site=args.site, channel_at=args.channel_at,
                   coordinator=args.coordinator or args.site == SITE_ALL,
                   discovery=args.discovery, peers=tuple(args.peers))


def _check_duration(duration: float | None) -> None:
    """:raises ConfigError: ``duration`` is given and not in (0, :data:`MAX_DURATION`]."""
    if duration is not None and not 0.0 < duration <= MAX_DURATION:
        raise ConfigError(f"parameter 'scenario.duration' (--duration) = {duration:g} s is out "
                          f'of range: a run of teleop-launch must be > 0 and <= '
                          f'{MAX_DURATION:g} s ({MAX_DURATION / 3600:g} h)')


def start(prep: Prepared) -> Started:
    """Start every node process (idle until :func:`run` gives them the start time).

    :raises KeystoreError: ``--keystore`` lacks an enclave of the run (nothing started).
    """
    from teleop_core.stepper import warm_kernels  # numba: not for a refused configuration

    args = prep.args
    # Load the compiled kernels once here, so that every node finds them in the on-disk cache.
    warm_kernels(prep.config)
    domain = args.domain_id if args.domain_id is not None else random.randint(1, 39)
    run_dir = Path(tempfile.mkdtemp(prefix='teleop-run-'))
    bag = prep.bag if prep.bag is not None else run_dir / 'bag'
    bag.parent.mkdir(parents=True, exist_ok=True)
    dds = dds_environment(args.transport, prep.profile, os.environ, _discovery(prep))
    for note in dds.notes:
        print(f'teleop-launch: {note}', file=sys.stderr)
    print(f'DDS profile: {prep.profile or "none"} ({prep.profile_why})')
    plan, own_security = secure_plan(launcher_plan(prep, run_dir, bag, dds), args.keystore)
    procs = node_processes(plan, args.config, run_dir)
    base = launcher_environment(os.environ, domain, dds, package_dirs())
    if prep.site.discovery != 'localhost':
        _own_environment(dds)
    os.environ.update(own_security)  # the launcher's probe joins the secured graph too
    server = _start_server(prep, run_dir, base)
    print(f'starting {len(procs)} nodes on ROS_DOMAIN_ID={domain} (logs in {run_dir})',
          flush=True)
    try:
        start_nodes(procs, {n.name: {**base, **n.env} for n in plan})
    except BaseException:
        if server is not None:
            stop_nodes([server])
        raise
    return Started(plan, procs, domain, run_dir, bag, _monitor(args), server,
                   _other_nodes(prep, plan))


def _discovery(prep: Prepared) -> Discovery:
    """The nodes' discovery: static peers, or the discovery server's address."""
    site, args = prep.site, prep.args
    peers = site.peers
    if site.discovery == 'server':
        host = '127.0.0.1' if site.coordinator else site.peers[0]
        peers = (server_address(host, args.server_port),)
    return Discovery(site.discovery, peers, args.discovery_explicit)


def _own_environment(dds: DdsEnvironment) -> None:
    """Give the launcher's own participant the nodes' discovery (set before rclpy starts).

    Under a discovery server it is a super client: it must see every endpoint of the run.
    """
    for name in dds.unset:
        os.environ.pop(name, None)
    os.environ.update(dds.values)
    if 'ROS_DISCOVERY_SERVER' in dds.values:
        os.environ[SUPER_CLIENT_ENV] = 'TRUE'


def _start_server(prep: Prepared, run_dir: Path, env: dict[str, str]) -> NodeProcess | None:
    """Start the discovery server of a ``--discovery server`` run at its coordinator."""
    if prep.site.discovery != 'server' or not prep.site.coordinator:
        return None
    server, server_env = server_process(prep.args.server_port, run_dir, env)
    print(f'starting the discovery server on UDP port {prep.args.server_port}', flush=True)
    start_nodes([server], {server.name: server_env})
    return server


def _other_nodes(prep: Prepared, plan: list[PlannedNode]) -> tuple[str, ...]:
    """The nodes the other site runs (none for ``--site all``)."""
    if not prep.site.split:
        return ()
    every = node_plan(PlanOptions(bag='', arm=prep.args.arm, channel_at=prep.site.channel_at))
    ours = {n.name for n in plan}
    return tuple(n.name for n in every if n.name not in ours)


def launcher_plan(prep: Prepared, run_dir: Path, bag: Path,
                  dds: DdsEnvironment) -> list[PlannedNode]:
    """The node plan of ``teleop-launch``: idle nodes, statistics files in ``run_dir``."""
    args = prep.args
    return node_plan(PlanOptions(
        bag=str(bag), custom_data=prep.custom_data, arm=args.arm, gains=args.gains,
        duration=args.duration, overrides=prep.overrides, arm_latency=args.arm_latency,
        stats_dir=run_dir, realtime_priority=args.realtime_priority, env=dds.values,
        site=prep.site.site, channel_at=prep.site.channel_at,
        recorder_at=prep.site.recorder_at))


def node_processes(plan: list[PlannedNode], config: str | Path,
                   log_dir: Path) -> list[NodeProcess]:
    """One ``python -m <module> --ros-args ...`` process per node, logging to ``log_dir``."""
    params_file = Path(config).resolve()
    return [NodeProcess(n.name, [sys.executable, '-m', n.module, *ros_args(n, params_file)],
                        log_dir / f'{n.name}.log') for n in plan]


def _monitor(args: argparse.Namespace) -> StallMonitor | None:
    """The host-stall monitor of a ``--diagnostics`` run.

    One level above every node: then only the host can make it wake late.
    """
    if not args.diagnostics:
        return None
    prio = args.realtime_priority
    return StallMonitor(priority=prio + 1 if prio > 0 else 0)


def run(prep: Prepared, started: Started) -> RunOutcome:
    """Discovery, common start time, the scenario, then every node stopped in order."""
    args = prep.args
    timed = {n.name for n in started.plan if n.timed}
    try:
        if prep.site.split:
            timing = SiteTiming(args.startup_timeout, args.site_timeout, args.lead,
                                prep.config.duration, args.max_clock_offset,
                                args.allow_clock_offset)
            outcome = supervise_site(started.procs, timed, prep.site, started.others,
                                     started.domain_id, timing,
                                     lambda: node_stats(started.run_dir), started.monitor)
        else:
            outcome = supervise(started.procs, timed, domain_id=started.domain_id,
                                startup_timeout=args.startup_timeout, lead=args.lead,
                                duration=prep.config.duration, monitor=started.monitor)
    finally:
        if started.server is not None:
            stop_nodes([started.server])  # after every node: they may still be discovering
    with stop_signals.stopping():  # the bag is closed whatever arrives meanwhile
        _close_bag(started.bag)
    return outcome


def _close_bag(bag: Path) -> None:
    """Rebuild the bag's index and metadata.yaml if the recorder could not (it was killed)."""
    if not bag.is_dir() or (bag / 'metadata.yaml').exists():
        return
    try:
        result = repair_bag(bag)
    except BagError as exc:
        print(f'teleop-launch: the recorder left no closed bag, and it cannot be repaired: '
              f'{exc}', file=sys.stderr)
        return
    print(f'teleop-launch: the recorder did not close the bag; rebuilt {bag} from its records '
          f'({result.messages} messages)', file=sys.stderr)


def failed_nodes(started: Started, outcome: RunOutcome) -> list[NodeProcess]:
    """The nodes that died or exited with an error, each named with the tail of its log."""
    if outcome.died is not None:
        died = outcome.died
        print(f"teleop-launch: node '{died.name}' died (exit code {died.returncode}); "
              f'stopped the rest. Its log: {died.log}', file=sys.stderr)
        _tail(died.log)
        return [died]
    bad = [p for p in started.procs if p.returncode not in (0, None)]
    for proc in bad:
        print(f"teleop-launch: node '{proc.name}' exited with code {proc.returncode}; log "
              f'{proc.log}', file=sys.stderr)
        _tail(proc.log)
    return bad


def report(prep: Prepared, started: Started, outcome: RunOutcome) -> dict[str, Any]:
    """Print the node statistics, host stalls and metrics; store them with a kept bag.

    The site that does not coordinate prints its node statistics only (it has handed them to
    the coordinator, whose report holds both sites).

    :raises BagError: the bag cannot be opened.
    :raises NoMetricsError: the bag holds no common master/slave samples.
    """
    config, start_ns = prep.config, outcome.start_ns
    print('nodes:')
    stats = node_stats(started.run_dir)
    print_node_stats(stats)
    if prep.gate is None:
        return {'nodes': stats}
    out: dict[str, Any] = {
        'config': str(prep.args.config), 'gains': config.gains, 'start_time_ns': start_ns,
        'duration': config.duration, 'domain_id': started.domain_id,
        'dds_profile': str(prep.profile) if prep.profile else None,
        'gate': {'certified': prep.gate.certified, 'message': prep.gate.message,
                 'forced': not prep.gate.certified},
        'nodes': stats}
    if started.monitor is not None:
        out['host_stalls'] = host_stalls(started.monitor, stats, config, start_ns)
    if prep.site.split:
        out['nodes'] = {**stats, **_other_site_stats(prep, started, outcome, out)}
    metrics = bag_metrics(started.bag, (start_ns, start_ns + round(config.duration * 1e9)))
    print_metrics(metrics)
    out['metrics'] = metrics.to_dict()
    if prep.args.compare:
        out.update(compare_offline(config, metrics))
    if prep.bag is not None:
        path = write_run_report(prep.bag, out)
        print(f'bag: {prep.bag} (run report {path})')
    return out


def _other_site_stats(prep: Prepared, started: Started, outcome: RunOutcome,
                      out: dict[str, Any]) -> dict[str, Any]:
    """Print the other site's node statistics; put both sites and the clock into ``out``."""
    site = prep.site.site
    other = other_site(site)
    theirs = outcome.sites.get(other, {})
    nodes = theirs.get('nodes', {})
    print(f'nodes of the {other} site ({theirs.get("host", "?")}):')
    print_node_stats(nodes)
    out['sites'] = {
        'coordinator': site, 'channel_at': prep.site.channel_at,
        'discovery': prep.site.discovery, 'clock': outcome.sites.get('clock'),
        site: {'host': socket.gethostname(), 'nodes': [p.name for p in started.procs],
               'outcome': 'done'},
        other: {'host': theirs.get('host'), 'nodes': sorted(nodes),
                'outcome': theirs.get('outcome', theirs.get('error', 'unknown'))}}
    return dict(nodes)


def clean_up(started: Started) -> None:
    """Remove the logs and statistics of a run that went well (and a temporary bag)."""
    shutil.rmtree(started.run_dir, ignore_errors=True)


def _tail(path: Path, lines: int = 15) -> None:
    try:
        text = path.read_text(encoding='utf-8', errors='replace').splitlines()
    except OSError:
        return
    for line in text[-lines:]:
        print(f'    | {line}', file=sys.stderr)
