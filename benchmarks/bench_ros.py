"""Benchmark of the distributed system over DDS (a measurement, not a timed test).

Runs ``teleop-launch`` for 20 s (default) and reports, per node: achieved loop and publish
rates, CPU share over the steady part of the run (from /proc, so start-up and shutdown are left
out), the channel's delivered-delay error and the delay measured by each receiver (median, p99,
max), loss and order, and the distributed versus offline mean |e1|.

    python benchmarks/bench_ros.py [--duration 20] [--gains baseline] [--arm sim|driver]
    python benchmarks/bench_ros.py --sampling-table      # the same loop offline (no DDS)

The driver path per rate, latency and preset over DDS: ``benchmarks/bench_driver.py``.

Goals: 1 kHz publish with zero loss, delay error p99 <= 0.5 ms, the whole system under
1.2 cores, the local loop at 4 kHz or more per side. The runs are ``--diagnostics`` runs (the
host-stall monitor, ``--compare``, ``--arm-latency``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from teleop_bringup.plan import PlanOptions, node_plan
from teleop_bringup.processes import NodeProcess
from teleop_bringup.workspace import package_dirs
from teleop_core.config import Side, load_config
from teleop_core.controller import C_K, O_TAU
from teleop_core.impedance import I_QDREF, I_QREF, command_from_controller
from teleop_core.metrics import GainMetrics, gain_metrics
from teleop_core.stepper import ArmStepper, SideStepper

REPO = Path(__file__).resolve().parent.parent
CONFIG = REPO / 'config' / 'teleop.yaml'
TICK = os.sysconf('SC_CLK_TCK')


def _env() -> dict[str, str]:
    """This checkout's packages first, so the launcher and its nodes run this code."""
    env = dict(os.environ)
    paths = [str(p) for p in package_dirs(REPO / 'src')]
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


NODE_OF_MODULE = {n.module: n.name for n in node_plan(PlanOptions(bag='', arm='driver'))}


def _name(cmd: str) -> str:
    module = cmd.split(' -m ', 1)[1].split(maxsplit=1)[0] if ' -m ' in cmd else cmd
    return NODE_OF_MODULE.get(module, module)


def run(duration: float, gains: str | None, arm: str, latency: float, *, domain: int,
        extra: list[str], config: Path = CONFIG) -> dict[str, Any]:
    """One launcher run; returns the run report plus the steady-state CPU shares."""
    tmp = Path(tempfile.mkdtemp(prefix='bench-ros-'))
    bag = tmp / 'bag'
    argv = [sys.executable, '-m', 'teleop_bringup.launcher', '--config', str(config),
            '--duration', str(duration), '--bag', str(bag), '--domain-id', str(domain),
            '--arm', arm, '--diagnostics', '--arm-latency', str(latency), '--compare', *extra]
    if gains:
        argv += ['--gains', gains]
    log = tmp / 'launcher.log'
    proc = NodeProcess('launcher', argv, log)
    proc.start(_env())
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
        if proc.running():
            proc.kill()
    text = log.read_text()
    if proc.returncode != 0:
        raise RuntimeError(f'launcher exit {proc.returncode}:\n{text}')
    report: dict[str, Any] = json.loads((bag / 'teleop_run.json').read_text())
    report['steady_cpu'] = {_name(kids[p]): (c1[p] - c0[p]) / (w1 - w0) for p in kids}
    report['launcher_output'] = text
    report['bag'] = str(bag)
    return report


def _print(report: dict[str, Any]) -> None:
    nodes = report['nodes']
    cpu = report['steady_cpu']
    print(f"gains {report['gains']}, duration {report['duration']:g} s, DDS profile "
          f"{report.get('dds_profile') or 'none (Fast DDS defaults)'}")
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
    hs = report.get('host_stalls')
    if hs:
        print(f"host stalls: {hs['count']} over {hs['threshold_ms']:g} ms on CPUs "
              f"{hs.get('cpus')}, longest {hs['max_ms']:.1f} ms, some CPU stalled "
              f"{hs['total_ms']:.1f} ms ({hs['scheduling']})")
        for side in ('master', 'slave'):
            r = nodes.get(side, {}).get('remote', {})
            if 'late_unexplained' in r:
                print(f"  {side}: {r['late_in_run']} remote_state samples more than 1 ms off "
                      f"during the run, "
                      f"{r['late_during_host_stalls']} during host stalls, "
                      f"{r['late_unexplained']} otherwise")
    m, off = report['metrics'], report.get('offline_metrics', {})
    if off:
        print(f"mean |e1|: distributed {m['mean_abs_e1']:.5f} rad, offline "
              f"{off['mean_abs_e1']:.5f} rad, relative difference "
              f"{report['mean_abs_e1_relative_difference'] * 100:.1f} %")
    print(f"rms tau_m1 {m['rms_tau_m1']:.2f} N m, settling {m['settling_time']}")


@dataclass(frozen=True)
class DriverOptions:
    """What the offline driver loop's side sends and how (docs/driver.md, what was tried)."""

    command: str = 'effort'
    """'effort': the torque; 'impedance': the law, run by the arm at every step."""
    predict: bool = False
    """Effort: run the controller on the state predicted over the latency (the node's)."""
    mid_hold: bool = False
    """With ``predict``: predict half a command period further (to the middle of the hold)."""
    k_cap: float | None = None
    """Clip the controller's k at this (the sampled-loop bound), N m s/rad."""
    extrapolate: bool = False
    """Impedance: the arm extrapolates the reference with its velocity since the command."""


def sampled_loop(gains: str, command_every: int, latency_steps: int, duration: float = 8.0,
                 options: DriverOptions = DriverOptions()) -> tuple[GainMetrics, float]:
    """Offline (no DDS) model of the driver path: sampled controller, held and delayed command.

    Both arms step at timing.dt; each controller runs every ``command_every`` steps on the
    measured state and its command acts ``latency_steps`` later and is held; remote samples
    cross the configured constant delay at the publish rate. Isolates the sampling limit.
    Returns the gain metrics and the share of published samples after 1 s with a torque at
    the limit (either arm, either joint).
    """
    c = load_config(CONFIG, gains=gains, duration=duration)
    pe, h_ns = c.publish_every, round(c.dt * 1e9)
    delay = {s: round(c.delay_to(s) / c.dt) for s in Side}
    arms = {s: ArmStepper(c, s) for s in Side}
    ctl = {s: SideStepper(c, s, builtin_operator=False) for s in Side}
    if options.k_cap is not None:
        for st in ctl.values():
            st.controller.vector[C_K] = min(st.controller.vector[C_K], options.k_cap)
    pending: dict[Side, deque[tuple[int, tuple[str, Any]]]] = {s: deque() for s in Side}
    lines: dict[Side, deque[tuple[int, np.ndarray]]] = {s: deque() for s in Side}
    rows, limit = [], c.controller.torque_limit
    for k in range(c.n_steps):
        t = k * c.dt
        arms[Side.MASTER].set_external_force(c.operator.force_at(t), 0.0)
        if k % pe == 0:
            for s in Side:
                lines[s].append((k, arms[s].x.copy()))
        for s in Side:
            line = lines[s.remote]
            while line and line[0][0] + delay[s] <= k:
                kk, x = line.popleft()
                ctl[s].receive(kk * h_ns, x[:2], x[2:])
            if k % command_every == 0:
                pending[s].append((k + latency_steps, _sampled_command(
                    ctl[s], arms[s].x.copy(), k, command_every, latency_steps, options)))
            while pending[s] and pending[s][0][0] <= k:
                _apply(arms[s], *pending[s].popleft()[1], k, options, c.dt)
        if k % pe == 0:
            m, sl = arms[Side.MASTER], arms[Side.SLAVE]
            rows.append((t, m.x[0], m.x[1], sl.x[0], sl.x[1], m.tau[0], m.tau[1], sl.tau[0],
                         sl.tau[1]))
        for s in Side:
            arms[s].advance(1)
    a = np.array(rows)
    late = a[a[:, 0] >= 1.0]
    sat = float(np.mean(np.any(np.abs(late[:, 5:9]) >= limit * (1.0 - 1e-9), axis=1)))
    return gain_metrics(a[:, 0], a[:, 1:3], a[:, 3:5], a[:, 5:7]), sat


def _sampled_command(st: SideStepper, x: np.ndarray, k: int, every: int, latency: int,
                     options: DriverOptions) -> tuple[str, Any]:
    """One controller period on the measured state ``x`` at step ``k``: the command to send."""
    ahead = latency + (every // 2 if options.mid_hold else 0) if options.predict else 0
    if ahead:
        st.arm.advance(x, st.out[O_TAU:O_TAU + 2].copy(), k, ahead, st.h_ns * 1e-9)
    st.k = k + ahead
    tau = st.control(x[:2], x[2:], every)
    if options.command == 'effort':
        return 'effort', tau
    return 'impedance', (command_from_controller(st.controller.vector, st.state, st.out,
                                                 st.t), k)


def _apply(arm: ArmStepper, kind: str, value: Any, k: int, options: DriverOptions,
           dt: float) -> None:
    if kind == 'effort':
        arm.command(value)
        return
    cmd, k_sent = value
    arm.command_impedance(cmd)
    if options.extrapolate:
        assert arm.impedance is not None
        arm.impedance[I_QREF:I_QREF + 2] += arm.impedance[I_QDREF:I_QDREF + 2] * (k - k_sent) * dt


def sampling_table() -> None:
    """Print the offline sampling-limit table: command rate x latency x gain preset."""
    print('offline sampled loop (no DDS), 8 s; stable = settles (|e1| < 0.05 rad to the end)')
    print(f"{'gains':9s} {'command Hz':>10s} {'latency ms':>10s} {'mean|e1|':>9s} "
          f"{'rms tau':>8s} {'settle s':>8s}")
    for gains in ('low', 'baseline', 'high'):
        for every in (1, 2, 4):
            for lat in (0, 2, 4, 8):
                m, _ = sampled_loop(gains, every, lat)
                print(f'{gains:9s} {4000 / every:10.0f} {lat * 0.25:10.2f} '
                      f'{m.mean_abs_e1:9.4f} {m.rms_tau_m1:8.2f} {m.settling_time!s:>8s}',
                      flush=True)


def main() -> None:
    """Command line."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--duration', type=float, default=20.0)
    p.add_argument('--config', type=Path, default=CONFIG,
                   help='parameter file of the run (default: config/teleop.yaml)')
    p.add_argument('--gains')
    p.add_argument('--arm', choices=('sim', 'driver'), default='sim')
    p.add_argument('--domain-id', type=int, default=97)
    p.add_argument('--sampling-table', action='store_true',
                   help='offline sampling-limit table of the driver path (no DDS)')
    p.add_argument('--json', help='also write the report here')
    p.add_argument('launcher_args', nargs='*', help='extra teleop-launch arguments (after --)')
    args = p.parse_args()
    extra = list(args.launcher_args)
    if args.sampling_table:
        sampling_table()
        return
    report = run(args.duration, args.gains, args.arm, 0.0, domain=args.domain_id, extra=extra,
                 config=args.config)
    _print(report)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2))


if __name__ == '__main__':
    main()
