"""``teleop-lmi``: certify the configured delays before launch (docs/stability.md).

Subcommands (all take ``--config``, ``--gains NAME``, ``--set name=value`` and ``--json``):

* ``certify [--condition sound|paper] [--arm driver [--rate HZ] [--latency S]]``: exit 0
  certified, 1 not certified, 2 bad input; ``--arm driver`` certifies the loop sampled at the
  driver's rate (default ``timing.publish_rate``) with its latency (default ``driver.latency``);
* ``driver-limits [--rate HZ] [--latency S]``: at that driver, which presets pass and the
  largest certified k of each; for the gains, the slowest rate and the largest latency;
* ``sweep --delays 0.05,0.1,...``: per delay (T_m = T_s), the paper condition's verdict, the LMI
  alpha and the exact alpha, next to tab:LMI_feasibility where the delay is one of its rows;
* ``max-delay``: the largest T_m = T_s with decay rate >= lmi.min_decay_rate, LMI and exact;
* ``simcheck``: the decay of a small perturbation in the nonlinear simulator against the exact
  rate.

The solvers load only once a command runs, so that ``--help`` and bad input answer at once.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from typing import Any

from teleop_core.config import TeleopConfig, load_config, parse_override
from teleop_core.errors import ConfigError
from teleop_lmi.errors import EquilibriumError
from teleop_lmi.legendre import LEGENDRE_ORDER
from teleop_lmi.paper_table import PAPER_TABLE

__all__ = ['main']

EXIT_OK, EXIT_NOT_CERTIFIED, EXIT_BAD_INPUT = 0, 1, 2


def _parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument('--config', default='config/teleop.yaml',
                        help='ROS 2 parameter file (default: %(default)s)')
    common.add_argument('--gains', default=None, help='gain preset: low | baseline | high')
    common.add_argument('--set', dest='overrides', action='append', default=[],
                        metavar='NAME=VALUE', help='override a parameter (repeatable)')
    common.add_argument('--json', action='store_true', help='print JSON instead of text')
    common.add_argument('--order', type=int, default=LEGENDRE_ORDER,
                        help='Legendre order N of the sound LMI (default: %(default)s, Wirtinger)')
    parser = argparse.ArgumentParser(prog='teleop-lmi', description=__doc__.split('\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    driver = argparse.ArgumentParser(add_help=False)
    driver.add_argument('--rate', type=float, default=None, metavar='HZ',
                        help='driver rate, Hz (default: timing.publish_rate)')
    driver.add_argument('--latency', type=float, default=None, metavar='S',
                        help='driver actuation latency, s (default: driver.latency)')
    cert = sub.add_parser('certify', parents=[common, driver],
                          help='certify the configured delays')
    cert.add_argument('--condition', choices=('sound', 'paper'), default='sound')
    cert.add_argument('--arm', choices=('sim', 'driver'), default='sim',
                      help="'driver': the loop sampled at the driver's rate and latency")
    sub.add_parser('driver-limits', parents=[common, driver],
                   help='presets, largest k, slowest rate and largest latency of the driver')
    sw = sub.add_parser('sweep', parents=[common], help='paper / LMI / exact per delay')
    sw.add_argument('--delays', default=','.join(f'{row[0]:g}' for row in PAPER_TABLE),
                    help='comma-separated one-way delays T_m = T_s, s (default: the rows of '
                         'tab:LMI_feasibility)')
    sub.add_parser('max-delay', parents=[common], help='largest certified delay')
    sub.add_parser('simcheck', parents=[common], help='simulator decay versus exact rate')
    return parser


def _load(args: argparse.Namespace) -> TeleopConfig:
    overrides = dict(parse_override(text) for text in args.overrides)
    return load_config(args.config, gains=args.gains, overrides=overrides)


def _delays(text: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(',') if x.strip()]
    except ValueError as exc:
        msg = f'--delays must be comma-separated numbers, got {text!r}'
        raise ConfigError(msg) from exc
    if not values:
        msg = '--delays needs at least one delay'
        raise ConfigError(msg)
    return values


def _fmt(x: float | None, spec: str = '.4g') -> str:
    return 'n/a' if x is None else format(x, spec)


def _emit(payload: dict[str, Any], text: str, as_json: bool) -> None:
    sys.stdout.write((json.dumps(payload, indent=2) if as_json else text) + '\n')


def _check_driver_args(args: argparse.Namespace, driver: bool) -> None:
    """Refuse driver options outside driver mode and bad values before the solvers load."""
    given = [name for name in ('rate', 'latency') if getattr(args, name) is not None]
    if given and not driver:
        verb = 'needs' if len(given) == 1 else 'need'
        msg = f"--{' and --'.join(given)} {verb} --arm driver"
        raise ConfigError(msg)
    for name, low_open in (('rate', True), ('latency', False)):
        val = getattr(args, name)
        if val is not None and not (math.isfinite(val) and (val > 0.0 if low_open
                                                            else val >= 0.0)):
            bound = '> 0 Hz' if low_open else '>= 0 s'
            msg = f'--{name} must be finite and {bound}, got {val!r}'
            raise ConfigError(msg)


def _cmd_certify(cfg: TeleopConfig, args: argparse.Namespace) -> int:
    driver = args.arm == 'driver'
    _check_driver_args(args, driver)
    if driver and args.condition != 'sound':
        msg = '--arm driver has only the sound condition'
        raise ConfigError(msg)
    from teleop_lmi.certificate import certify
    from teleop_lmi.driver import certify_driver

    cert = (certify_driver(cfg, args.rate, args.latency) if driver
            else certify(cfg, condition=args.condition, order=args.order))
    payload = cert.to_dict()
    payload.pop('paper', None)
    if cert.paper is not None:
        payload['paper'] = dict(vars(cert.paper))
    lines = [
        f'condition        {cert.condition}' + (' (sampled driver loop)' if driver else ''),
        f'gains            {cert.gains}',
        f'delays           T_m = {cert.forward_delay:g} s, T_s = {cert.backward_delay:g} s',
    ]
    if driver:
        lines.append(f'driver           {cert.driver_rate:g} Hz, latency '
                     f'{(cert.driver_latency or 0.0) * 1e3:g} ms')
    lines += [
        f'required alpha   {cert.min_decay_rate:g} 1/s',
        f'certified alpha  {_fmt(cert.alpha_lmi)} 1/s',
        f'exact alpha      {_fmt(cert.alpha_exact)} 1/s',
        f'solver status    {cert.solver_status}',
        f'verified max eig {_fmt(cert.verified_max_eig, ".3e")}',
    ]
    if not driver:
        lines.append(f'loop gain peak   {_fmt(cert.loop_gain_peak, ".4f")} (delay-independent '
                     f'stability: {cert.delay_independent})')
    lines.append(cert.message)
    _emit(payload, '\n'.join(lines), args.json)
    return EXIT_OK if cert.certified else EXIT_NOT_CERTIFIED


def _cmd_driver_limits(cfg: TeleopConfig, args: argparse.Namespace) -> int:
    _check_driver_args(args, True)
    from teleop_lmi.driver import driver_limits

    res = driver_limits(cfg, args.rate, args.latency)
    lines = [f'driver {res.rate:g} Hz, latency {res.latency * 1e3:g} ms, T_m = '
             f'{cfg.forward_delay:g} s, T_s = {cfg.backward_delay:g} s, required decay rate '
             f'{cfg.min_decay_rate:g} 1/s']
    lines += [f'  {g:<9} {"certified" if ok else "NOT certified"}'
              for g, ok in res.presets.items()]
    lines.append(f'  largest certified k {_fmt(res.max_k)} N m s/rad (for any a: the linear '
                 'loop has no a)')
    rates = ', '.join(f'{r:.4g} {"ok" if ok else "NO"}' for r, ok in res.rates.items())
    lat = 'none' if res.max_latency is None else f'{res.max_latency * 1e3:.3g} ms'
    lines += [f'gains {res.gains} at {res.latency * 1e3:g} ms, admissible rates (Hz): {rates}',
              f'  slowest certified rate {_fmt(res.min_rate)} Hz',
              f'gains {res.gains} at {res.rate:g} Hz: largest certified latency {lat} '
              '(0.05 ms grid)']
    _emit(res.to_dict(), '\n'.join(lines), args.json)
    return EXIT_OK


def _cmd_sweep(cfg: TeleopConfig, args: argparse.Namespace) -> int:
    delays = _delays(args.delays)  # bad input is refused before the solvers load
    from teleop_lmi.certificate import sweep

    rows = sweep(cfg, delays, order=args.order)
    table = {row[0]: row for row in PAPER_TABLE}
    out = []
    lines = [f'gains {cfg.gains}, T_m = T_s = T; paper margin = max min(-lambda_max(Theta_m), '
             '-lambda_max(Theta_s))',
             f"{'T (s)':>7} {'paper status':>22} {'paper margin':>13} {'paper printed':>27} "
             f"{'alpha LMI':>10} {'alpha exact':>11}"]
    for row in rows:
        printed = table.get(round(row.delay, 6))
        shown = 'n/a' if printed is None else f'{printed[1]:g} ({printed[2]})'
        lines.append(f'{row.delay:7.3f} {row.paper_status:>22} {_fmt(row.paper_margin, ".3e"):>13} '
                     f'{shown:>27} {_fmt(row.alpha_lmi):>10} {row.alpha_exact:11.4g}')
        item = dict(vars(row))
        item['paper_printed'] = None if printed is None else {'margin': printed[1],
                                                              'status': printed[2]}
        out.append(item)
    _emit({'gains': cfg.gains, 'rows': out}, '\n'.join(lines), args.json)
    return EXIT_OK


def _cmd_max_delay(cfg: TeleopConfig, args: argparse.Namespace) -> int:
    from teleop_lmi.certificate import max_delay

    res = max_delay(cfg, order=args.order)
    cap = ' (no crossing below the search cap)' if res.exact_capped else ''
    lines = [f'gains {cfg.gains}: largest T_m = T_s with decay rate >= {res.min_decay_rate:g} 1/s',
             f'  LMI    {res.lmi * 1e3:8.1f} ms one-way ({2 * res.lmi * 1e3:.1f} ms round trip)',
             f'  exact  {res.exact * 1e3:8.1f} ms one-way ({2 * res.exact * 1e3:.1f} ms round '
             f'trip){cap}',
             f'  ratio  {res.ratio:.3f} (LMI / exact)']
    _emit({'gains': cfg.gains, **res.to_dict()}, '\n'.join(lines), args.json)
    return EXIT_OK


def _cmd_simcheck(cfg: TeleopConfig, args: argparse.Namespace) -> int:
    from teleop_lmi.sim_check import simulated_decay

    res = simulated_decay(cfg)
    lines = [f'gains {cfg.gains}: perturbation {res.perturbation:g} rad on q_m1 at the '
             'equilibrium, operator force off',
             f'  simulator decay  {res.alpha_sim:.4g} 1/s (fit on [{res.fit_start:g}, '
             f'{res.fit_end:g}] s)',
             f'  linear loop      {res.alpha_linear:.4g} 1/s (same perturbation, same fit)',
             f'  exact alpha      {res.alpha_exact:.4g} 1/s (asymptotic rate)',
             f'  sim vs linear    {res.relative_error:+.3f}',
             f'  saturated        {res.saturated}',
             f'  equilibrium gap  {res.equilibrium_gap:.2e} rad (sim end vs solved)']
    _emit({'gains': cfg.gains, **res.to_dict()}, '\n'.join(lines), args.json)
    return EXIT_OK


_COMMANDS = {'certify': _cmd_certify, 'sweep': _cmd_sweep, 'max-delay': _cmd_max_delay,
             'simcheck': _cmd_simcheck, 'driver-limits': _cmd_driver_limits}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``teleop-lmi``; returns the exit code."""
    args = _parser().parse_args(argv)
    try:
        cfg = _load(args)
        return _COMMANDS[args.command](cfg, args)
    except (ConfigError, EquilibriumError) as exc:
        sys.stderr.write(f'teleop-lmi: error: {exc}\n')
        return EXIT_BAD_INPUT


if __name__ == '__main__':
    sys.exit(main())
