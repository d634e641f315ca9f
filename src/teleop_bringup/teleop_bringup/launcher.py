"""``teleop-launch``: certify, start every node as its own process, run, stop in order, report.

::

    teleop-launch --config config/teleop.yaml [--gains NAME] [--duration S] [--bag DIR] [--force]

1. The configuration is loaded and validated (exit 2 on a bad value, naming the key).
2. The configured delays are certified with ``teleop_lmi.certify(config, condition='sound')``;
   a configuration that is not certified is refused before any node starts (exit 1, the verdict
   printed). ``--force`` starts anyway, with a loud warning that is also stored in the bag's
   ``custom_data``.
3. Every node starts as its own OS process (``python -m <module>``, the same ``main()`` the
   ``ros2 run`` entry point calls) on an isolated ``ROS_DOMAIN_ID`` with discovery limited to
   localhost, all sharing one scenario start time a few seconds ahead.
4. After discovery it runs for the duration, then stops the nodes in order (operator, sides,
   arms, channel, recorder) with SIGINT, escalating to SIGTERM and SIGKILL of the process group.
   If a node dies, the rest are stopped and the exit code is 3, naming the node.
5. It prints the run's metrics (``teleop_core.report.scan_bag`` on the recorded
   joint_states) and the link statistics of every node, and stores them as ``teleop_run.json``
   next to the bag.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.utilities import try_shutdown

from teleop_bringup.dds_profile import PROFILE_ENV, resolve_dds_profile
from teleop_bringup.workspace import package_dirs
from teleop_core.bag import BagError
from teleop_core.config import Side, TeleopConfig, load_config, parse_override
from teleop_core.errors import ConfigError
from teleop_core.metrics import GainMetrics
from teleop_core.report import scan_bag
from teleop_core.sim import simulate
from teleop_core.stalls import StallMonitor, classify_late
from teleop_core.stepper import warm_kernels
from teleop_core.topics import (
    CUSTOM_CERTIFICATE,
    CUSTOM_DDS_PROFILE,
    CUSTOM_WARNING,
    RUN_TOPICS,
    run_metadata,
)
from teleop_runtime.errors import DdsProfileError, LaunchError
from teleop_runtime.runner import RT_PRIORITY_ENV

__all__ = ['EXIT_CONFIG', 'EXIT_DIED', 'EXIT_REFUSED', 'EXIT_STOP', 'Gate', 'NodeProcess',
           'certify_config', 'forced_warning', 'main', 'node_plan', 'run_custom_data']

EXIT_REFUSED = 1
EXIT_CONFIG = 2
EXIT_DIED = 3
EXIT_STOP = 4


@dataclass(frozen=True)
class Gate:
    """Verdict of the LMI certificate on the configured delays."""

    certified: bool
    message: str
    details: dict[str, Any] | None = None


def certify_config(config: TeleopConfig) -> Gate:
    """Certify the configured delays with ``teleop_lmi`` (not certified when unavailable)."""
    try:
        # Optional at import time: the certifier lives in another package (and branch).
        from teleop_lmi import (  # type: ignore[attr-defined,import-not-found,unused-ignore]
            certify,
        )
    except ImportError as exc:
        return Gate(False, f'cannot certify: teleop_lmi.certify is not importable ({exc})')
    cert = certify(config, condition='sound')
    return Gate(bool(cert.certified), str(cert.message), dict(cert.to_dict()))


@dataclass
class NodeProcess:
    """One node process: its name, module and arguments; started in its own process group."""

    name: str
    module: str
    args: list[str]
    log: Path
    proc: subprocess.Popen[bytes] | None = None
    returncode: int | None = None
    extra: dict[str, str] = field(default_factory=dict)

    def start(self, env: dict[str, str], python: str) -> None:
        """Start the process (stdout and stderr to the log file)."""
        env = {**env, **self.extra}
        with self.log.open('wb') as out:
            self.proc = subprocess.Popen(
                [python, '-m', self.module, *self.args], env=env, stdout=out,
                stderr=subprocess.STDOUT, start_new_session=True)

    def poll(self) -> int | None:
        """Exit code if the process has ended."""
        if self.proc is None:
            return None
        self.returncode = self.proc.poll()
        return self.returncode

    def stop(self, timeout: float = 5.0) -> int:
        """SIGINT, then SIGTERM, then SIGKILL of the group; returns the exit code."""
        assert self.proc is not None
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 3.0),
                          (signal.SIGKILL, 3.0)):
            if self.proc.poll() is not None:
                break
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.proc.wait(wait)
            except subprocess.TimeoutExpired:
                continue
        code = self.proc.wait()
        # Reap anything left in the group (a node never forks, but be certain).
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.proc.pid, signal.SIGKILL)
        self.returncode = code
        return code


def forced_warning(gate: Gate) -> str:
    """The warning of a run started although its delays are not certified."""
    return ('WARNING: FORCED RUN: the configured delays are NOT certified by the LMI gate '
            f'({gate.message}); stability is not guaranteed')


def run_custom_data(config: TeleopConfig, config_path: str | Path, gate: Gate,
                    profile: Path | None, source: str) -> list[str]:
    """``key=value`` entries the recorder stores in the bag's ``custom_data``.

    The run configuration, the gate's verdict (and the warning of a forced run), the Fast DDS
    profile and which tool started the run; ``teleop-report`` reads them back.
    """
    meta = run_metadata(config, config_path=str(Path(config_path).resolve()),
                        certified=str(gate.certified).lower(), source=source)
    meta[CUSTOM_CERTIFICATE] = gate.message
    meta[CUSTOM_DDS_PROFILE] = str(profile or 'none')
    custom = [f'{key}={value}' for key, value in meta.items()]
    if not gate.certified:
        custom.append(f'{CUSTOM_WARNING}={forced_warning(gate)}')
    return custom


RECORDER_INBOX = 'recorder_inbox'
"""Graph name of the node that holds the recorder's subscriptions (teleop_runtime.inbox)."""

TIMED_NODES = ('operator', 'master', 'slave', 'master_arm', 'slave_arm', 'recorder')
"""Nodes that get the common start time after discovery (the recorder stores it in the bag)."""


def node_plan(args: argparse.Namespace, config_path: str, run_dir: Path,
              bag: Path, custom_data: Sequence[str]) -> list[NodeProcess]:
    """Describe the node processes of a run, in start order (reverse of the stop order)."""
    # Every value is passed as ``-p <node>:<name>:=<value>``: a plain ``-p name:=value`` applies to
    # all nodes and loses against a node's own section of the parameter file.
    shared: list[tuple[str, str]] = []
    if args.gains:
        shared.append(('gains', str(args.gains)))
    if args.duration is not None:
        shared.append(('scenario.duration', repr(float(args.duration))))
    for text in args.set or []:
        name, value = parse_override(text)
        shared.append((name, json.dumps(value)))
    shared.append(('start_time_ns', '-1'))

    def ros(name: str, *extra: tuple[str, str]) -> list[str]:
        out = ['--ros-args', '--params-file', config_path]
        for key, value in [*shared, *extra, ('stats_file', str(run_dir / f'{name}.json'))]:
            out += ['-p', f'{name}:{key}:={value}']
        return out

    entries: list[tuple[str, str, list[str]]] = [
        ('recorder', 'teleop_recorder.recorder',
         ros('recorder', ('bag', str(bag)),
             ('custom_data', json.dumps(list(custom_data) or [''])))),
        ('channel', 'teleop_channel.channel_node', ros('channel')),
    ]
    if args.arm == 'driver':
        latency = ('command_latency', repr(float(args.arm_latency)))
        entries += [('master_arm', 'teleop_master.arm_sim', ros('master_arm', latency)),
                    ('slave_arm', 'teleop_slave.arm_sim', ros('slave_arm', latency))]
    entries += [
        ('slave', 'teleop_slave.slave', ros('slave', ('arm', args.arm))),
        ('master', 'teleop_master.master', ros('master', ('arm', args.arm))),
        ('operator', 'teleop_master.operator_node', ros('operator')),
    ]
    return [NodeProcess(name, module, argv, run_dir / f'{name}.log',
                        extra=_priority_env(args.realtime_priority))
            for name, module, argv in entries]


def _priority_env(prio: int) -> dict[str, str]:
    """Scheduling of a node process: SCHED_RR at ``--realtime-priority``, every node alike.

    All at one level: a priority difference between DDS participants delayed their endpoint
    matching by 0.5-2 s here (measured: the recorder at one level below missed up to 1.2 s of the
    start of a topic), and a lower-priority writer on the shared-memory transport can hold a port
    lock that real-time threads then wait on (stalls of 50-670 ms, more frequent with
    lower-priority threads).
    """
    return {RT_PRIORITY_ENV: str(min(99, prio))} if prio > 0 else {}


def _stop_order(nodes: list[NodeProcess]) -> list[NodeProcess]:
    order = ['operator', 'master', 'slave', 'master_arm', 'slave_arm', 'channel', 'recorder']
    return sorted(nodes, key=lambda n: order.index(n.name))


def _raise_if_died(nodes: list[NodeProcess]) -> None:
    """:raises LaunchError: naming the first node that has exited."""
    dead = [n for n in nodes if n.poll() is not None]
    if dead:
        raise LaunchError(f"node '{dead[0].name}' died during start-up (exit code "
                          f'{dead[0].returncode}); see {dead[0].log}')


def _wait_for_graph(probe: Node, deadline: float, nodes: list[NodeProcess]) -> None:
    """Wait until every recorded topic has a publisher and the recorder among its subscribers.

    The bag must hold each topic from t = 0: a reader matched after the first samples gets them
    late (retransmitted from the writer's history) or not at all.
    """
    while True:
        missing = []
        for topic in RUN_TOPICS:
            full = f'/{topic}'
            subs = {i.node_name for i in probe.get_subscriptions_info_by_topic(full)}
            if not probe.count_publishers(full) or RECORDER_INBOX not in subs:
                missing.append(full)
        if not missing:
            return
        _raise_if_died(nodes)
        if time.monotonic() > deadline:
            raise LaunchError(f"topic(s) {', '.join(missing)} not connected (a publisher and "
                              'the recorder) before the start-up timeout')
        time.sleep(0.05)


def _discover_and_start(names: Sequence[str], domain_id: int, timeout: float,
                        nodes: list[NodeProcess], lead: float) -> int:
    """Wait until every node is discovered, then give the timed ones a common start time.

    :returns: the start time (ROS time, ns).
    :raises LaunchError: a node died, was not discovered in time, or refused the start time.
    """
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    try:
        probe = rclpy.create_node('teleop_launch_probe', context=ctx,
                                  start_parameter_services=False, enable_rosout=False)
        deadline = time.monotonic() + timeout
        missing = set(names)
        while missing:
            _raise_if_died(nodes)
            missing = set(names) - set(probe.get_node_names())
            if not missing:
                break
            if time.monotonic() > deadline:
                raise LaunchError(f"node(s) {', '.join(sorted(missing))} not discovered after "
                                  f'{timeout:g} s')
            time.sleep(0.1)
        _wait_for_graph(probe, deadline, nodes)
        # A node answers its parameter services once its constructor is done and it spins.
        clients = {n: AsyncParameterClient(probe, n) for n in names}
        for name, client in clients.items():
            if not client.wait_for_services(timeout_sec=max(1.0, deadline - time.monotonic())):
                raise LaunchError(f"node '{name}' offers no parameter service")
        ready = [c.get_parameters(['use_sim_time']) for c in clients.values()]
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(probe)
        for fut in ready:
            left = max(1.0, deadline - time.monotonic())
            executor.spin_until_future_complete(fut, timeout_sec=left)
        clients = {n: c for n, c in clients.items() if n in TIMED_NODES}
        start_ns = time.time_ns() + round(lead * 1e9)
        param = Parameter('start_time_ns', Parameter.Type.INTEGER,  # type: ignore[no-untyped-call]
                          start_ns)
        futures = {n: c.set_parameters([param]) for n, c in clients.items()}
        for name, fut in futures.items():
            executor.spin_until_future_complete(fut, timeout_sec=5.0)
            result = fut.result()  # type: ignore[no-untyped-call]
            if result is None or not result.results[0].successful:
                reason = 'no answer' if result is None else result.results[0].reason
                raise LaunchError(f"node '{name}' refused the start time: {reason}")
        executor.shutdown()
        probe.destroy_node()  # type: ignore[no-untyped-call]
        return start_ns
    finally:
        try_shutdown(context=ctx)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='teleop-launch', description=__doc__.split('\n\n')[0])
    p.add_argument('--config', required=True, help='ROS 2 parameter file (config/teleop.yaml)')
    p.add_argument('--gains', choices=('low', 'baseline', 'high'), help='gain preset')
    p.add_argument('--duration', type=float, help='run length, s (default: scenario.duration)')
    p.add_argument('--bag', help='directory of the new bag (default: a temporary one, removed)')
    p.add_argument('--force', action='store_true',
                   help='start even when the delays are not certified (loud warning, recorded)')
    p.add_argument('--arm', choices=('sim', 'driver'), default='sim',
                   help="arm backend: built-in model, or 'driver' with one arm_sim per side")
    p.add_argument('--arm-latency', type=float, default=0.0, metavar='S',
                   help="extra command latency of the arm_sim nodes (with --arm driver)")
    p.add_argument('--set', action='append', metavar='NAME=VALUE',
                   help='override a scenario parameter (repeatable)')
    p.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID (default: a random one, 1-39)')
    p.add_argument('--startup-timeout', type=float, default=30.0,
                   help='seconds the nodes may take to start and be discovered')
    p.add_argument('--lead', type=float, default=1.0,
                   help='seconds between the start command and the scenario start t = 0')
    p.add_argument('--realtime-priority', type=int, default=10, metavar='PRIO',
                   help='SCHED_RR priority of every node process, all at the same level '
                   '(0 = normal scheduling; falls back to normal without the privilege)')
    p.add_argument('--transport', choices=('UDPv4', 'SHM', 'default'), default='default',
                   help="Fast DDS builtin transport of the nodes; 'default': what rmw_fastrtps "
                   'picks (shared memory plus UDP on localhost). UDPv4 or SHM also set '
                   'ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET, because under LOCALHOST rmw_fastrtps '
                   'replaces the builtin transports with its own')
    p.add_argument('--dds-profile', metavar='FILE|none',
                   help='Fast DDS XML profile of every node (FASTRTPS_DEFAULT_PROFILES_FILE); '
                   'default: the one already in the environment, else fastdds.xml beside '
                   "--config; 'none': Fast DDS defaults")
    p.add_argument('--compare', action='store_true',
                   help='also run the offline simulator on the same scenario and compare')
    return p


def _print_metrics(metrics: GainMetrics, samples: int) -> None:
    d = metrics.to_dict()
    print(f'metrics over {samples} common samples:')
    for key, value in d.items():
        print(f'  {key:28s} {value}')


def _link_summary(run_dir: Path) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for path in sorted(run_dir.glob('*.json')):
        out[path.stem] = json.loads(path.read_text(encoding='utf-8'))
    for name, st in out.items():
        cpu = st.get('cpu', {}).get('cpu_share', 0.0)
        if 'remote' in st:
            r = st['remote']
            e = r['delay_error_ms']
            print(f"  {name:10s} cpu {cpu:5.2f}  step {st['step_rate_hz']:7.1f} Hz  publish "
                  f"{st['published'].get('rate_hz', 0.0):7.1f} Hz  remote {r['received']} "
                  f"lost {r['lost']} reordered {r['reordered']}  delay error median "
                  f"{e['median']:.3f} p99 {e['p99']:.3f} max {e['max']:.3f} ms")
        elif name == 'channel':
            for line in ('forward', 'backward'):
                e = st[line]['delivery_error_ms']
                print(f"  channel    cpu {cpu:5.2f}  {line:8s} {st[line]['delivered']} "
                      f"delivered, error median {e['median']:.3f} p99 {e['p99']:.3f} max "
                      f"{e['max']:.3f} ms")
        else:
            print(f'  {name:10s} cpu {cpu:5.2f}')
    total = sum(st.get('cpu', {}).get('cpu_share', 0.0) for st in out.values())
    print(f'  total      cpu {total:5.2f} cores (CPU time / wall time of each node, summed)')
    return out


def _host_stalls(monitor: StallMonitor, stats: dict[str, Any], config: TeleopConfig,
                 start_ns: int) -> dict[str, Any]:
    """Match each side's late remote samples against the host stalls; print and return it.

    Only samples due inside the scenario window count: the monitor covers it, and what is still
    in flight when the nodes are stopped meets the shutdown, not the run.
    """
    end_ns = start_ns + round(config.duration * 1e9)
    out: dict[str, Any] = monitor.summary()
    stalls = monitor.stalls  # merged and sorted on every access: once here
    out['intervals_ns'] = [list(iv) for iv in stalls[:10_000]]
    per_cpu = ', '.join(f"CPU {c} {v['count']}" for c, v in out['per_cpu'].items())
    print(f"host stalls during the run: {out['count']} over {out['threshold_ms']:g} ms "
          f"({per_cpu}), longest {out['max_ms']:.1f} ms, some CPU stalled for "
          f"{out['total_ms']:.1f} ms in all ({out['scheduling']})")
    for side in Side:
        remote = stats.get(side.value, {}).get('remote')
        if remote is None:
            continue
        delay_ns = round(config.delay_to(side) * 1e9)
        late = [(stamp + delay_ns, stamp + delay_ns + round(err_ms * 1e6))
                for stamp, err_ms in remote.get('late', [])]
        inside = [m for m in late if start_ns <= m[0] <= end_ns]
        got = classify_late(inside, stalls)
        remote['late_in_run'] = got.late
        remote['late_after_run'] = len(late) - len(inside)
        remote['late_during_host_stalls'] = got.during_stalls
        remote['late_unexplained'] = got.unexplained
        print(f'  {side.value:6s} remote_state more than 1 ms off during the run: {got.late} of '
              f"{remote['received']}, {got.during_stalls} during host stalls, "
              f'{got.unexplained} otherwise ({len(late) - len(inside)} more after its end)')
    return out


def main(argv: Sequence[str] | None = None) -> int:  # noqa: PLR0911, PLR0912 - one procedure
    """Entry point of ``teleop-launch``; returns the exit code."""
    args = _parser().parse_args(argv)
    try:
        overrides = dict(parse_override(t) for t in args.set or [])
        config = load_config(args.config, gains=args.gains, duration=args.duration,
                             overrides=overrides)
    except ConfigError as exc:
        print(f'teleop-launch: configuration error: {exc}', file=sys.stderr)
        return EXIT_CONFIG
    try:
        profile, profile_why = resolve_dds_profile(args.dds_profile, args.config, os.environ)
    except DdsProfileError as exc:
        print(f'teleop-launch: {exc}', file=sys.stderr)
        return EXIT_CONFIG
    gate = certify_config(config)
    verdict = 'CERTIFIED' if gate.certified else 'NOT CERTIFIED'
    text = gate.message if gate.message.startswith(verdict) else f'{verdict}: {gate.message}'
    print(f'LMI gate: {text}')
    custom = run_custom_data(config, args.config, gate, profile, 'teleop-launch')
    if not gate.certified:
        if not args.force:
            print('teleop-launch: refusing to start: the configured delays are not certified '
                  '(use --force to run anyway)', file=sys.stderr)
            return EXIT_REFUSED
        print('!' * 78 + f'\n{forced_warning(gate)}\n' + '!' * 78, file=sys.stderr)

    # Load the compiled kernels once here, so that every node finds them in the on-disk cache.
    warm_kernels(config)

    domain = args.domain_id if args.domain_id is not None else random.randint(1, 39)
    run_dir = Path(tempfile.mkdtemp(prefix='teleop-run-'))
    keep_bag = args.bag is not None
    bag = Path(args.bag) if keep_bag else run_dir / 'bag'
    if bag.exists():
        print(f'teleop-launch: bag directory {bag} exists already, not overwriting',
              file=sys.stderr)
        return EXIT_CONFIG
    bag.parent.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain)
    if args.transport == 'default':
        env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    else:
        # Measured: with the range at LOCALHOST the nodes still open shared-memory ports
        # whatever FASTDDS_BUILTIN_TRANSPORTS says.
        if env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET') != 'SUBNET':
            print(f"teleop-launch: --transport {args.transport} needs "
                  f"ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (was "
                  f"{env['ROS_AUTOMATIC_DISCOVERY_RANGE']}); using SUBNET", file=sys.stderr)
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
        env['FASTDDS_BUILTIN_TRANSPORTS'] = args.transport
    if profile is None:
        env.pop(PROFILE_ENV, None)
    else:
        env[PROFILE_ENV] = str(profile)
    print(f'DDS profile: {profile or "none"} ({profile_why})')
    env['PYTHONPATH'] = os.pathsep.join([*map(str, package_dirs()), env.get('PYTHONPATH', '')])
    nodes = node_plan(args, str(Path(args.config).resolve()), run_dir, bag, custom)
    start_ns = 0
    print(f'starting {len(nodes)} nodes on ROS_DOMAIN_ID={domain} (logs in {run_dir})',
          flush=True)
    code = 0
    died: NodeProcess | None = None
    # One level above every timed node: only the host can make it wake late.
    monitor = StallMonitor(priority=args.realtime_priority + 1 if args.realtime_priority > 0
                           else 0)
    try:
        for node in nodes:
            node.start(env, sys.executable)
            print(f'  started {node.name} (pid {node.proc.pid if node.proc else "?"})',
                  flush=True)
        start_ns = _discover_and_start([n.name for n in nodes], domain, args.startup_timeout,
                                       nodes, args.lead)
        end_ns = start_ns + round(config.duration * 1e9)
        print(f'running for {config.duration:g} s ...', flush=True)
        monitor.start()
        while time.time_ns() < end_ns:
            dead = [n for n in nodes if n.poll() is not None]
            if dead:
                died = dead[0]
                break
            time.sleep(0.05)
    except LaunchError as exc:
        print(f'teleop-launch: {exc}', file=sys.stderr)
        code = EXIT_DIED
    except KeyboardInterrupt:
        print('teleop-launch: interrupted, stopping the nodes', file=sys.stderr)
        code = EXIT_STOP
    finally:
        monitor.stop()
        for node in _stop_order(nodes):
            if node.proc is not None:
                node.stop()
    if died is not None:
        print(f"teleop-launch: node '{died.name}' died (exit code {died.returncode}); "
              f'stopped the rest. Its log: {died.log}', file=sys.stderr)
        _tail(died.log)
        return EXIT_DIED
    bad = [n for n in nodes if n.returncode not in (0, None)]
    for n in bad:
        print(f"teleop-launch: node '{n.name}' exited with code {n.returncode}; log {n.log}",
              file=sys.stderr)
        _tail(n.log)
    if code:
        return code
    print('nodes:')
    stats = _link_summary(run_dir)
    stalls = _host_stalls(monitor, stats, config, start_ns)
    report: dict[str, Any] = {'config': str(args.config), 'gains': config.gains,
                              'start_time_ns': start_ns,
                              'duration': config.duration, 'domain_id': domain,
                              'dds_profile': str(profile) if profile else None,
                              'gate': {'certified': gate.certified, 'message': gate.message,
                                       'forced': not gate.certified},
                              'nodes': stats, 'host_stalls': stalls}
    try:
        scanned = scan_bag(bag, window=(start_ns, start_ns + round(config.duration * 1e9)))
    except BagError as exc:
        print(f'teleop-launch: {exc}', file=sys.stderr)
        return EXIT_STOP
    if scanned.metrics is None or scanned.error:
        print(f'teleop-launch: the bag {bag} gives no metrics: '
              f"{scanned.error or 'no common master/slave samples'}", file=sys.stderr)
        return EXIT_STOP
    metrics = scanned.metrics
    _print_metrics(metrics, metrics.samples)
    report['metrics'] = metrics.to_dict()
    if args.compare:
        offline = simulate(config).metrics
        rel = abs(metrics.mean_abs_e1 - offline.mean_abs_e1) / offline.mean_abs_e1
        print(f'offline teleop-sim mean |e1| {offline.mean_abs_e1:.5f} rad, distributed '
              f'{metrics.mean_abs_e1:.5f} rad: relative difference {rel * 100:.1f} %')
        report['offline_metrics'] = offline.to_dict()
        report['mean_abs_e1_relative_difference'] = rel
    if keep_bag:
        (bag / 'teleop_run.json').write_text(json.dumps(report, indent=2), encoding='utf-8')
        print(f'bag: {bag} (run report {bag / "teleop_run.json"})')
    if bad:
        return EXIT_STOP
    shutil.rmtree(run_dir, ignore_errors=True)
    return 0


def _tail(path: Path, lines: int = 15) -> None:
    try:
        text = path.read_text(encoding='utf-8', errors='replace').splitlines()
    except OSError:
        return
    for line in text[-lines:]:
        print(f'    | {line}', file=sys.stderr)


if __name__ == '__main__':
    raise SystemExit(main())
