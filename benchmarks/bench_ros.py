"""Benchmark of the distributed system over DDS (a measurement, not a timed test).

Runs ``teleop-launch`` for 20 s (default) and reports, per node: achieved loop and publish
rates, CPU share over the steady part of the run (from /proc, so start-up and shutdown are left
out), the channel's delivered-delay error and the delay measured by each receiver (median, p99,
max), loss and order, and the distributed versus offline mean |e1|.

    python benchmarks/bench_ros.py [--duration 20] [--gains baseline] [--arm sim|driver]
    python benchmarks/bench_ros.py --driver-sweep        # stability of the driver path

Goals (issue 4): 1 kHz publish with zero loss, delay error p99 <= 0.5 ms, the whole system
under 1.2 cores, the local loop at 4 kHz or more per side.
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

REPO = Path(__file__).resolve().parent.parent
CONFIG = REPO / 'config' / 'teleop.yaml'
TICK = os.sysconf('SC_CLK_TCK')


def _env() -> dict[str, str]:
    env = dict(os.environ)
    paths = [str(REPO / 'src' / p) for p in ('teleop_core', 'teleop_lmi', 'teleop_master',
                                             'teleop_slave', 'teleop_channel')]
    env['PYTHONPATH'] = os.pathsep.join([*paths, env.get('PYTHONPATH', '')])
    return env


def _children(pid: int) -> dict[int, str]:
    out = {}
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / 'stat').read_text()
            cmd = (entry / 'cmdline').read_bytes().replace(b'\0', b' ').decode()
        except OSError:
            continue
        if int(stat.rsplit(')', 1)[1].split()[1]) == pid:
            out[int(entry.name)] = cmd
    return out


def _cpu_seconds(pid: int) -> float:
    try:
        fields = (Path('/proc') / str(pid) / 'stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return float('nan')
    return (int(fields[11]) + int(fields[12])) / TICK


def _name(cmd: str) -> str:
    module = cmd.split(' -m ', 1)[1].split(maxsplit=1)[0] if ' -m ' in cmd else cmd
    return {'teleop_master.master': 'master', 'teleop_slave.slave': 'slave',
            'teleop_channel.channel_node': 'channel', 'teleop_channel.recorder': 'recorder',
            'teleop_master.operator': 'operator', 'teleop_master.arm_sim': 'master_arm',
            'teleop_slave.arm_sim': 'slave_arm'}.get(module, module)


def run(duration: float, gains: str | None, arm: str, latency: float, *, domain: int,
        extra: list[str]) -> dict[str, Any]:
    """One launcher run; returns the run report plus the steady-state CPU shares."""
    tmp = Path(tempfile.mkdtemp(prefix='bench-ros-'))
    bag = tmp / 'bag'
    argv = [sys.executable, '-m', 'teleop_channel.launcher', '--config', str(CONFIG),
            '--duration', str(duration), '--bag', str(bag), '--domain-id', str(domain),
            '--arm', arm, '--arm-latency', str(latency), '--compare', *extra]
    if gains:
        argv += ['--gains', gains]
    log = tmp / 'launcher.log'
    with log.open('wb') as out:
        proc = subprocess.Popen(argv, env=_env(), stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True)
    try:
        while b'running for' not in log.read_bytes():
            if proc.poll() is not None:
                raise RuntimeError(log.read_text())
            time.sleep(0.05)
        t_run = time.monotonic()
        time.sleep(min(3.0, duration / 4))
        kids = _children(proc.pid)
        c0 = {p: _cpu_seconds(p) for p in kids}
        w0 = time.monotonic()
        time.sleep(max(0.5, duration - (time.monotonic() - t_run) - 1.0))
        c1 = {p: _cpu_seconds(p) for p in kids}
        w1 = time.monotonic()
        proc.wait(duration + 120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, 9)
            proc.wait()
    text = log.read_text()
    if proc.returncode != 0:
        raise RuntimeError(f'launcher exit {proc.returncode}:\n{text}')
    report: dict[str, Any] = json.loads((bag / 'teleop_run.json').read_text())
    report['steady_cpu'] = {_name(kids[p]): (c1[p] - c0[p]) / (w1 - w0) for p in kids}
    report['launcher_output'] = text
    return report


def _print(report: dict[str, Any]) -> None:
    nodes = report['nodes']
    cpu = report['steady_cpu']
    print(f"gains {report['gains']}, duration {report['duration']:g} s")
    print(f"{'node':10s} {'cpu':>5s} {'loop Hz':>9s} {'steps Hz':>9s} {'publish Hz':>10s}  "
          'link')
    for name in sorted(cpu):
        st = nodes.get(name, {})
        loop = st.get('ticks', st.get('commands', {})).get('rate_hz', float('nan'))
        steps = st.get('step_rate_hz', float('nan'))
        pub = st.get('published', {}).get('rate_hz', float('nan'))
        link = ''
        if 'remote' in st:
            r = st['remote']
            e = r['delay_error_ms']
            link = (f"remote_state: {r['received']} received, lost {r['lost']}, reordered "
                    f"{r['reordered']}; delay error median {e['median']:.3f} p99 "
                    f"{e['p99']:.3f} max {e['max']:.3f} ms")
        elif name == 'channel':
            parts = []
            for line in ('forward', 'backward'):
                e = st[line]['delivery_error_ms']
                parts.append(f"{line} {st[line]['delivered']} delivered, error median "
                             f"{e['median']:.3f} p99 {e['p99']:.3f} max {e['max']:.3f} ms")
            link = '; '.join(parts)
        print(f'{name:10s} {cpu[name]:5.2f} {loop:9.1f} {steps:9.1f} {pub:10.1f}  {link}')
    print(f'total cpu (steady state): {sum(cpu.values()):.2f} cores')
    m, off = report['metrics'], report.get('offline_metrics', {})
    if off:
        print(f"mean |e1|: distributed {m['mean_abs_e1']:.5f} rad, offline "
              f"{off['mean_abs_e1']:.5f} rad, relative difference "
              f"{report['mean_abs_e1_relative_difference'] * 100:.1f} %")
    print(f"rms tau_m1 {m['rms_tau_m1']:.2f} N m, settling {m['settling_time']}")


def driver_sweep(duration: float, domain: int, extra: list[str]) -> None:
    """Driver path (side node + arm_sim over topics) per gain preset and command latency."""
    print(f"{'gains':9s} {'latency ms':>10s} {'mean|e1|':>9s} {'rms tau':>8s} "
          f"{'peak':>6s} {'settle':>7s}  verdict")
    for gains in ('low', 'baseline', 'high'):
        for latency in (0.0, 0.001, 0.002, 0.005):
            rep = run(duration, gains, 'driver', latency, domain=domain, extra=extra)
            m = rep['metrics']
            settled = m['settling_time'] is not None
            stable = settled and m['rms_tau_m1'] < 0.5 * 200.0
            print(f'{gains:9s} {latency * 1e3:10.1f} {m["mean_abs_e1"]:9.4f} '
                  f'{m["rms_tau_m1"]:8.2f} {m["peak_tau_m1"]:6.1f} {m["settling_time"]!s:>7s}'
                  f"  {'stable' if stable else 'NOT stable'}", flush=True)


def main() -> None:
    """Command line."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--duration', type=float, default=20.0)
    p.add_argument('--gains')
    p.add_argument('--arm', choices=('sim', 'driver'), default='sim')
    p.add_argument('--domain-id', type=int, default=97)
    p.add_argument('--driver-sweep', action='store_true')
    p.add_argument('--json', help='also write the report here')
    p.add_argument('launcher_args', nargs='*', help='extra teleop-launch arguments (after --)')
    args = p.parse_args()
    extra = list(args.launcher_args)
    if args.driver_sweep:
        driver_sweep(min(args.duration, 8.0), args.domain_id, extra)
        return
    report = run(args.duration, args.gains, args.arm, 0.0, domain=args.domain_id, extra=extra)
    _print(report)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2))


if __name__ == '__main__':
    main()
