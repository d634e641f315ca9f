"""Soak benchmark: the whole system for a long run (a measurement, not a timed test).

Runs ``teleop-launch`` for 10 min (default) and prints, per node, the rates and delay errors of
its statistics, the memory growth (VmRSS from /proc, a few seconds into the scenario and a few
seconds before its end), and, from the bag, the loss and reordering of every joint-state stream.

    python benchmarks/bench_soak.py [--duration 600] [--gains baseline] [--json]

Node statistics keep their first 2^19 events (about 8.7 min at 1 kHz); the counts go on.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from teleop_bringup.workspace import package_dirs

REPO = Path(__file__).resolve().parent.parent
CONFIG = REPO / 'config' / 'teleop.yaml'
_MODULES = {'teleop_recorder.recorder': 'recorder', 'teleop_channel.channel_node': 'channel',
            'teleop_slave.slave': 'slave', 'teleop_master.master': 'master',
            'teleop_master.operator_node': 'operator', 'teleop_master.arm_sim': 'master_arm',
            'teleop_slave.arm_sim': 'slave_arm'}


def _env() -> dict[str, str]:
    """This checkout's packages first, so the launcher and its nodes run this code."""
    env = dict(os.environ)
    paths = [str(p) for p in package_dirs(REPO / 'src')]
    env['PYTHONPATH'] = os.pathsep.join([*paths, env.get('PYTHONPATH', '')])
    return env


def _nodes(launcher: int) -> dict[str, int]:
    """Node name -> pid of the launcher's children."""
    out = {}
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / 'stat').read_text().rsplit(')', 1)[1].split()[1])
            cmd = (entry / 'cmdline').read_bytes().split(b'\0')
        except (OSError, IndexError, ValueError):
            continue
        if ppid == launcher and b'-m' in cmd:
            module = cmd[cmd.index(b'-m') + 1].decode()
            out[_MODULES.get(module, module)] = int(entry.name)
    return out


def _rss_kib(pid: int) -> int | None:
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def _wait_for(proc: subprocess.Popen[str], log: Path, text: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while text not in log.read_text(errors='replace'):
        if proc.poll() is not None or time.monotonic() > deadline:
            raise SystemExit(f'the launcher did not get to {text!r}:\n{log.read_text()}')
        time.sleep(0.2)


def _run(args: argparse.Namespace, work: Path) -> dict[str, Any]:
    """One launcher run, RSS sampled near its start and end; the figures of the run."""
    bag, log = work / 'bag', work / 'launcher.log'
    cmd = [sys.executable, '-m', 'teleop_bringup.launcher', '--config', str(CONFIG),
           '--duration', str(args.duration), '--bag', str(bag)]
    if args.gains:
        cmd += ['--gains', args.gains]
    with log.open('w') as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, text=True,
                                env=_env())
    try:
        _wait_for(proc, log, 'running for', 120.0)
        t0 = time.monotonic()
        time.sleep(min(5.0, args.duration / 4))
        nodes = _nodes(proc.pid)
        rss0 = {n: _rss_kib(p) for n, p in nodes.items()}
        time.sleep(max(0.0, args.duration - (time.monotonic() - t0) - min(5.0, args.duration / 4)))
        rss1 = {n: _rss_kib(p) for n, p in nodes.items()}
        code = proc.wait(args.duration + 120.0)
    finally:
        if proc.poll() is None:
            proc.terminate()
            proc.wait(60.0)
    report = json.loads((bag / 'teleop_run.json').read_text()) if code == 0 else {}
    return {'exit_code': code, 'log': log.read_text(errors='replace')[-3000:] if code else '',
            'rss_kib': {n: {'start': rss0[n], 'end': rss1[n]} for n in nodes},
            'span_s': args.duration - 2 * min(5.0, args.duration / 4),
            'report': report, 'bag': _bag_figures(bag) if code == 0 else {}}


def _bag_figures(bag: Path) -> dict[str, Any]:
    from teleop_core.report import scan_bag
    r = scan_bag(bag)
    return {'joint_states': r.joint_states, 'remote_lost': r.remote_lost,
            'remote_reordered': r.remote_reordered,
            'delays_ms': {k: {'median': d.median_ms, 'p99': d.p99_ms, 'max': d.max_ms}
                          for k, d in r.delays.items()},
            'bag_mib': sum(p.stat().st_size for p in bag.iterdir()) / 2**20}


def _rates(stats: Any, prefix: str = '') -> list[str]:
    """``name=value`` of every rate and p99 figure in a node's statistics."""
    out: list[str] = []
    if isinstance(stats, dict):
        for key, value in stats.items():
            name = f'{prefix}{key}'
            if isinstance(value, dict):
                out += _rates(value, name + '.')
            elif isinstance(value, (int, float)) and ('rate_hz' in key or key == 'p99'):
                out.append(f'{name}={value:.4g}')
    return out


def _print(res: dict[str, Any]) -> None:
    print(f"exit code {res['exit_code']}")
    if res['exit_code']:
        print(res['log'])
    print(f"memory (VmRSS over {res['span_s']:.0f} s of the scenario):")
    for node, r in sorted(res['rss_kib'].items()):
        if r['start'] and r['end']:
            growth = (r['end'] - r['start']) / max(res['span_s'], 1e-9) * 60
            print(f"  {node:<10} {r['start'] / 1024:7.1f} -> {r['end'] / 1024:7.1f} MiB "
                  f'({growth:+.1f} KiB/min)')
    for node, stats in sorted((res['report'].get('nodes') or {}).items()):
        print(f'  {node:<10} ' + ', '.join(_rates(stats)[:8]))
    bag = res['bag']
    if bag:
        print(f"bag: {bag['bag_mib']:.1f} MiB; delays (ms): {bag['delays_ms']}")
        for side, js in bag['joint_states'].items():
            print(f"  {side}/joint_states: {js['count']} msgs, lost {js['lost']}, reordered "
                  f"{js['reordered']}; remote_state lost {bag['remote_lost'][side]}, "
                  f"reordered {bag['remote_reordered'][side]}")
    metrics = res['report'].get('metrics')
    if metrics:
        print(f"metrics: mean |e1| {metrics.get('mean_abs_e1')}, "
              f"peak tau_m1 {metrics.get('peak_tau_m1')}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--duration', type=float, default=600.0, help='scenario length, s')
    p.add_argument('--gains', help='gain preset (default: the file\'s)')
    p.add_argument('--json', action='store_true', help='print the figures as JSON')
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix='teleop-soak-') as tmp:
        res = _run(args, Path(tmp))
    if args.json:
        print(json.dumps(res, default=str))
    else:
        _print(res)
    return 0 if res['exit_code'] == 0 else 1


if __name__ == '__main__':
    raise SystemExit(main())
