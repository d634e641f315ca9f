"""``teleop-sim``: the offline closed loop (both sides, in-process delay channel, no DDS).

Usage::

    teleop-sim --config config/teleop.yaml [--gains NAME] [--duration S] [--out DIR] [--json]
               [--set NAME=VALUE ...]
    teleop-sim study gains [--config ...] [--duration S] [--out DIR] [--json]

Exit codes: 0 success, 2 bad input (configuration, arguments), 3 the run failed (an arm
diverged).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any

from teleop_core.bag import BagError, new_bag_path
from teleop_core.config import TeleopConfig, load_config, parse_override
from teleop_core.errors import ArmDivergedError, ConfigError
from teleop_core.schema import GAIN_PRESETS

__all__ = ['PAPER_GAIN_TABLE', 'main']

PAPER_GAIN_TABLE: dict[str, dict[str, float]] = {
    # tab:gainresults of the paper: mean |e1| (rad), settling (s), RMS and peak tau_m1 (N m).
    'low': {'mean_abs_e1': 0.047, 'settling_time': 5.8, 'rms_tau_m1': 18.0, 'peak_tau_m1': 189.0},
    'baseline': {'mean_abs_e1': 0.015, 'settling_time': 1.1, 'rms_tau_m1': 30.0,
                 'peak_tau_m1': 200.0},
    'high': {'mean_abs_e1': 0.018, 'settling_time': 3.8, 'rms_tau_m1': 37.0,
             'peak_tau_m1': 200.0},
}
EXIT_BAD_INPUT = 2
EXIT_RUN_FAILED = 3


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument('--config', default='config/teleop.yaml',
                   help='ROS 2 parameter file (default: %(default)s)')
    p.add_argument('--duration', type=float, default=None, help='run length in s')
    p.add_argument('--out', default=None, help='directory for the PNG figures')
    p.add_argument('--json', action='store_true', help='print one JSON object on stdout')
    p.add_argument('--set', dest='overrides', action='append', default=[], metavar='NAME=VALUE',
                   help='override one parameter, e.g. --set scenario.anchor=own (repeatable)')
    p.add_argument('--no-progress', action='store_true', help='never show a progress bar')


def _run_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='teleop-sim', description='Offline closed-loop run of the '
                                'delayed bilateral teleoperator; prints the gain-table metrics.',
                                epilog="'teleop-sim study gains' runs the three gain presets.")
    _common(p)
    p.add_argument('--gains', choices=GAIN_PRESETS, default=None,
                   help="gain preset (tab:gainsets); default: the file's 'gains'")
    p.add_argument('--bag', default=None, metavar='DIR',
                   help='also write the run to a new rosbag2 (MCAP) bag in DIR, with the topics '
                   'of a distributed run')
    return p


def _study_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='teleop-sim study gains',
                                description='Run the three gain presets and print the gain '
                                'table next to the paper (tab:gainresults).')
    _common(p)
    return p


def _progress(config: TeleopConfig, enabled: bool, label: str) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm
    # Shown only when the run outlasts two seconds (cold compile, long durations).
    return tqdm(total=round(config.duration, 3), unit='sim s', delay=2.0, desc=label,
                file=sys.stderr, leave=False, bar_format='{l_bar}{bar}| {n:.1f}/{total:.1f} s')


def _simulate(config: TeleopConfig, show: bool, label: str) -> Any:
    from teleop_core.sim import simulate
    bar = _progress(config, show, label)
    if bar is None:
        return simulate(config)
    done = [0.0]

    def tick(t: float) -> None:
        bar.update(t - done[0])
        done[0] = t
    try:
        return simulate(config, progress=tick)
    finally:
        bar.close()


def _summary(config: TeleopConfig) -> dict[str, Any]:
    return {'config': config.source, 'gains': config.gains, 'k': config.controller.k,
            'a': config.controller.a, 'forward_delay_s': config.forward_delay,
            'backward_delay_s': config.backward_delay, 'dt_s': config.dt,
            'duration_s': config.duration, 'anchor': config.anchor_mode}


def sim_bag_metadata(config: TeleopConfig) -> dict[str, str]:
    """Custom metadata of an offline run's bag (the recorder stores the same keys)."""
    from teleop_core.topics import CUSTOM_START_NS, run_metadata
    meta = run_metadata(config, config_path=str(config.source),
                        certified='not checked (offline run)', source='teleop-sim')
    meta[CUSTOM_START_NS] = '0'
    return meta


def _fmt(x: float | None, spec: str, unit: str = '') -> str:
    return 'never' if x is None else format(x, spec) + (f' {unit}' if unit else '')


def _print_metrics(config: TeleopConfig, m: dict[str, Any]) -> None:
    print(f"teleop-sim: {config.source}, gains {config.gains} (k={config.controller.k:g}, "
          f"a={config.controller.a:g}), T_m={config.forward_delay:g} s, "
          f"T_s={config.backward_delay:g} s, dt={config.dt:g} s, {config.duration:g} s, "
          f"anchor {config.anchor_mode}")
    print(f"  mean |e1|               {m['mean_abs_e1']:.4f} rad")
    print(f"  mean |e2|               {m['mean_abs_e2']:.4f} rad")
    print(f"  settling (|e1| < 0.05)  {_fmt(m['settling_time'], '.2f', 's')}")
    print(f"  max |e1| after settling {_fmt(m['max_abs_e1_after_settling'], '.4f', 'rad')}")
    print(f"  max |e2| after settling {_fmt(m['max_abs_e2_after_settling'], '.4f', 'rad')}")
    print(f"  RMS tau_m1              {m['rms_tau_m1']:.1f} N m")
    print(f"  peak tau_m1             {m['peak_tau_m1']:.1f} N m")


def _load(args: argparse.Namespace, gains: str | None) -> TeleopConfig:
    overrides = dict(parse_override(o) for o in args.overrides)
    return load_config(args.config, gains=gains, duration=args.duration, overrides=overrides)


def run(argv: Sequence[str]) -> int:
    """The single-run command."""
    args = _run_parser().parse_args(argv)
    config = _load(args, args.gains)
    from teleop_core.sim import check_size
    check_size(config)
    if args.bag:
        new_bag_path(args.bag)  # refused before the run, not after it
    result = _simulate(config, not args.no_progress, f'teleop-sim {config.gains}')
    metrics = result.metrics.to_dict()
    figures: list[str] = []
    if args.out:
        from teleop_core.plots import plot_run
        figures = [str(p) for p in plot_run(result.signals(), args.out)]
    bag = None
    if args.bag:
        from teleop_core.bag import write_sim_bag
        bag = str(write_sim_bag(result, args.bag, custom=sim_bag_metadata(config)))
    if args.json:
        print(json.dumps({**_summary(config), 'metrics': metrics, 'figures': figures,
                          'bag': bag}))
    else:
        _print_metrics(config, metrics)
        for f in figures:
            print(f'  figure: {f}')
        if bag:
            print(f'  bag: {bag}')
    return 0


def _comment(measured: dict[str, dict[str, Any]]) -> list[str]:
    def e1(name: str) -> float:
        return float(measured[name]['mean_abs_e1'])

    lines = []
    high_worse = e1('high') > e1('baseline')
    low_worst = e1('low') > max(e1('baseline'), e1('high'))
    lines.append(f"- high gains worse than baseline in mean |e1| (paper: yes): "
                 f"{'yes' if high_worse else 'no'}")
    lines.append(f"- low gains worst in mean |e1| (paper: yes): {'yes' if low_worst else 'no'}")
    rms = [float(measured[n]['rms_tau_m1']) for n in GAIN_PRESETS]
    lines.append('- RMS tau_m1 grows with the gains (paper: 18 -> 30 -> 37 N m): '
                 + ('yes' if rms[0] < rms[1] < rms[2] else 'no')
                 + ' (' + ' -> '.join(f'{x:.1f}' for x in rms) + ' N m)')
    lines.append('- the adaptive terms are small next to k r: the loop acts mostly as a delayed PD '
                 'coupling, so the gain trends follow k (docs/paper.md).')
    return lines


def study(argv: Sequence[str]) -> int:
    """The gain study: the three presets, next to tab:gainresults."""
    args = _study_parser().parse_args(argv)
    results = {}
    for name in GAIN_PRESETS:
        config = _load(args, name)
        results[name] = _simulate(config, not args.no_progress, f'gains {name}')
    measured = {n: r.metrics.to_dict() for n, r in results.items()}
    figure = None
    if args.out:
        from teleop_core.plots import plot_gain_study
        figure = str(plot_gain_study([r.signals() for r in results.values()], args.out))
    if args.json:
        print(json.dumps({'measured': measured, 'paper': PAPER_GAIN_TABLE,
                          'config': _summary(results['baseline'].config), 'figure': figure}))
        return 0
    print('Gain study (tab:gainsets): measured ("ours") next to the paper (tab:gainresults)')
    head = ('case', 'k', 'a', 'mean|e1| ours', 'paper', 'settling s ours', 'paper',
            'RMS tau_m1 ours', 'paper', 'peak tau_m1 ours', 'paper')
    rows = [head]
    for name, r in results.items():
        m, p = measured[name], PAPER_GAIN_TABLE[name]
        c = r.config.controller
        rows.append((name, f'{c.k:g}', f'{c.a:g}', f"{m['mean_abs_e1']:.4f}",
                     f"{p['mean_abs_e1']:.3f}", _fmt(m['settling_time'], '.2f'),
                     f"{p['settling_time']:.1f}", f"{m['rms_tau_m1']:.1f}",
                     f"{p['rms_tau_m1']:.0f}", f"{m['peak_tau_m1']:.1f}",
                     f"{p['peak_tau_m1']:.0f}"))
    widths = [max(len(row[i]) for row in rows) for i in range(len(head))]
    for row in rows:
        print('  '.join(cell.rjust(w) if i else cell.ljust(w)
                        for i, (cell, w) in enumerate(zip(row, widths, strict=True))))
    print('Comment:')
    for line in _comment(measured):
        print(line)
    if figure:
        print(f'figure: {figure}')
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``teleop-sim`` console script."""
    args = list(sys.argv[1:] if argv is None else argv)
    try:
        if args[:1] == ['study']:
            if args[1:2] != ['gains']:
                print("teleop-sim: error: the only study is 'gains' (teleop-sim study gains)",
                      file=sys.stderr)
                return EXIT_BAD_INPUT
            return study(args[2:])
        return run(args)
    except (ConfigError, BagError) as exc:
        print(f'teleop-sim: error: {exc}', file=sys.stderr)
        return EXIT_BAD_INPUT
    except ArmDivergedError as exc:
        print(f'teleop-sim: error: {exc}', file=sys.stderr)
        return EXIT_RUN_FAILED


if __name__ == '__main__':
    sys.exit(main())
