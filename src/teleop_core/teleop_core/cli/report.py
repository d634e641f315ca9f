"""``teleop-report``: inspect and report on recorded runs (distributed or ``teleop-sim --bag``).

Usage::

    teleop-report info BAG [--json]
    teleop-report metrics BAG [--json]
    teleop-report plot BAG --out DIR
    teleop-report compare BAG_A BAG_B [...] --out DIR [--json]
    teleop-report export BAG --csv DIR
    teleop-report repair BAG

Exit codes: 0 success; 2 bad input, including a bag that cannot be opened or that breaks off
part-way (what was readable is still reported, then the error).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from datetime import UTC, datetime
from typing import Any

from teleop_core.bag import BagError, BagReader
from teleop_core.report import LATE_MS, BagReport, scan_bag
from teleop_core.topics import CUSTOM_GAINS

__all__ = ['main']

EXIT_BAD_INPUT = 2


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='teleop-report', description='Inspect and report on '
                                'recorded teleoperation runs (rosbag2 bags).')
    sub = p.add_subparsers(dest='command', required=True)
    s = sub.add_parser('info', help='what ros2 bag info shows, plus the run configuration')
    s.add_argument('bag')
    s.add_argument('--json', action='store_true')
    s = sub.add_parser('metrics', help='gain-table metrics, channel delay, loss, saturation')
    s.add_argument('bag')
    s.add_argument('--json', action='store_true')
    s = sub.add_parser('plot', help="the paper's figures as PNG")
    s.add_argument('bag')
    s.add_argument('--out', required=True)
    s = sub.add_parser('compare', help='gain-study figure and a metrics table for several runs')
    s.add_argument('bags', nargs='+')
    s.add_argument('--out', required=True)
    s.add_argument('--json', action='store_true')
    s = sub.add_parser('export', help='one CSV per topic with flattened fields')
    s.add_argument('bag')
    s.add_argument('--csv', required=True, metavar='DIR')
    s = sub.add_parser('repair', help='rebuild a bag whose recorder was killed (no '
                       'metadata.yaml): MCAP summary and metadata.yaml from its records')
    s.add_argument('bag')
    return p


def _time(ns: int) -> str:
    return datetime.fromtimestamp(ns / 1e9, tz=UTC).isoformat(timespec='milliseconds')


def _info(args: argparse.Namespace) -> int:
    with BagReader(args.bag) as reader:
        info = reader.info()
        damaged = reader.damaged
    status = 0
    if damaged:
        print(f'teleop-report: error: bag {args.bag} is damaged: {damaged}; the figures below '
              'count only its readable messages', file=sys.stderr)
        status = EXIT_BAD_INPUT
    if args.json:
        print(json.dumps({**info.to_dict(), 'damaged': damaged}))
        return status
    print(f'Files:        {info.path}')
    print(f'Storage:      {info.storage}')
    print(f'Duration:     {info.duration_s:.3f} s')
    print(f'Start:        {_time(info.start_ns)} ({info.start_ns} ns)')
    print(f'End:          {_time(info.end_ns)} ({info.end_ns} ns)')
    print(f'Messages:     {info.message_count}')
    print('Topics:')
    width = max((len(t.name) for t in info.topics), default=10)
    for t in info.topics:
        rate = '-' if t.rate_hz is None else f'{t.rate_hz:.1f} Hz'
        print(f'  {t.name:<{width}}  {t.msgtype:<32} {t.count:>8}  {rate}')
    if info.custom:
        print('Run configuration (custom metadata):')
        for key, value in sorted(info.custom.items()):
            print(f'  {key} = {value}')
    return status


def _fmt(x: float | None, spec: str = '.4f', unit: str = '') -> str:
    return '-' if x is None else format(x, spec) + (f' {unit}' if unit else '')


def _print_metrics(r: BagReport) -> None:
    print(f'Run: {r.info.path}  ({r.title()})')
    m = r.metrics
    if m is None:
        print('  no paired master/slave joint states: no gain metrics')
    else:
        print(f'  mean |e1|               {m.mean_abs_e1:.4f} rad')
        print(f'  mean |e2|               {m.mean_abs_e2:.4f} rad')
        print(f"  settling (|e1| < 0.05)  {_fmt(m.settling_time, '.3f', 's')}")
        print(f'  RMS tau_m1              {m.rms_tau_m1:.2f} N m')
        print(f'  peak tau_m1             {m.peak_tau_m1:.2f} N m')
        print(f'  paired samples          {m.samples}')
    for key, d in r.delays.items():
        print(f'  delay {key:<10}        median {_fmt(d.median_ms, ".3f")} ms, '
              f'p99 {_fmt(d.p99_ms, ".3f")} ms, max {_fmt(d.max_ms, ".3f")} ms ({d.count} msgs)')
    for key, d in r.lateness.items():
        side = key.removeprefix('to_')
        print(f'  lateness {key:<10}     median {_fmt(d.median_ms, ".3f")} ms, '
              f'max {_fmt(d.max_ms, ".3f")} ms against the delay in force; '
              f'{r.late.get(side, 0)} later than {LATE_MS:g} ms')
    for c in r.delay_changes:
        if c['reason'] == 'update':
            print(f"  delay change            {c['line']} {c['old_s']:g} s -> {c['new_s']:g} s "
                  f"at {_time(c['time_ns'])}")
    for side, js in r.joint_states.items():
        print(f"  {side}/joint_states      {js['count']} msgs, lost {js['lost']}, "
              f"missing at start {js['missing_at_start']}, "
              f"reordered {js['reordered']}; remote_state lost {r.remote_lost[side]}, "
              f'reordered {r.remote_reordered[side]}')
    for side, share in r.saturation_share.items():
        print(f"  saturation share {side:<7} {_fmt(None if share is None else 100 * share, '.2f')}"
              ' %')


def _fail_if_partial(r: BagReport) -> int:
    if r.error:
        print(f'teleop-report: error: {r.error}', file=sys.stderr)
        return EXIT_BAD_INPUT
    return 0


def _metrics(args: argparse.Namespace) -> int:
    r = scan_bag(args.bag)
    if args.json:
        print(json.dumps(r.to_dict()))
    else:
        _print_metrics(r)
    return _fail_if_partial(r)


def _plot(args: argparse.Namespace) -> int:
    from teleop_core.plots import plot_run
    r = scan_bag(args.bag, series=True)
    for path in plot_run(r.signals(), args.out):
        print(f'figure: {path}')
    return _fail_if_partial(r)


def _compare(args: argparse.Namespace) -> int:
    from teleop_core.plots import plot_gain_study
    reports = [scan_bag(b, series=True) for b in args.bags]
    figure = plot_gain_study([r.signals() for r in reports], args.out)
    rows: list[dict[str, Any]] = []
    for r in reports:
        m = r.metrics
        rows.append({'bag': r.info.path, 'gains': r.info.custom.get(CUSTOM_GAINS, '?'),
                     **({} if m is None else m.to_dict()),
                     'delay_to_slave_ms': r.delays['to_slave'].median_ms,
                     'delay_to_master_ms': r.delays['to_master'].median_ms})
    if args.json:
        print(json.dumps({'runs': rows, 'figure': str(figure)}))
    else:
        head = ('run', 'gains', 'mean|e1| rad', 'settling s', 'RMS tau_m1', 'peak tau_m1',
                'T_m ms', 'T_s ms')
        table = [head] + [
            (row['bag'], row['gains'], _fmt(row.get('mean_abs_e1')),
             _fmt(row.get('settling_time'), '.2f'), _fmt(row.get('rms_tau_m1'), '.1f'),
             _fmt(row.get('peak_tau_m1'), '.1f'), _fmt(row['delay_to_slave_ms'], '.2f'),
             _fmt(row['delay_to_master_ms'], '.2f')) for row in rows]
        widths = [max(len(str(r[i])) for r in table) for i in range(len(head))]
        for row in table:
            print('  '.join(str(c).ljust(w) for c, w in zip(row, widths, strict=True)))
        print(f'figure: {figure}')
    worst = 0
    for r in reports:
        worst = max(worst, _fail_if_partial(r))
    return worst


def _export(args: argparse.Namespace) -> int:
    from teleop_core.report import export_csv
    paths, error = export_csv(args.bag, args.csv)
    for topic, path in sorted(paths.items()):
        print(f'{topic}: {path}')
    if error:
        print(f'teleop-report: error: {error}', file=sys.stderr)
        return EXIT_BAD_INPUT
    return 0


def _repair(args: argparse.Namespace) -> int:
    from teleop_core.crash_safe_bag import repair_bag
    result = repair_bag(args.bag)
    print(f'repaired {result.path}: {result.messages} messages on {result.topics} topics, '
          f'{len(result.custom)} run configuration entries')
    if result.damage:
        print(f'  the original broke off: {result.damage} (what followed is lost)')
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``teleop-report`` console script."""
    args = _parser().parse_args(argv)
    handler = {'info': _info, 'metrics': _metrics, 'plot': _plot, 'compare': _compare,
               'export': _export, 'repair': _repair}[args.command]
    try:
        return handler(args)
    except BagError as exc:
        print(f'teleop-report: error: {exc}', file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == '__main__':
    sys.exit(main())
