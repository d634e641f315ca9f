"""The driver path over DDS: driver rate x command latency x gain preset against sim mode.

Each run is a real ``teleop-launch --arm driver`` (side nodes, one ``arm_sim`` per side, channel,
operator, recorder; each run in its own ROS domain, taken under ``flock /tmp/teleop-dds.lock``
so that runs of other checkouts do not overlap), plus the sim-mode run of each preset as the
reference. It prints one row per run: driver rate, added command latency, preset, whether the
certificate covers the combination, rms tau of the master joint 1 (absolute and relative to the
preset's sim-mode run), the share of torque samples at the limit after the transient (both sides,
both joints) and mean |e1|. A measurement, not a test (docs/driver.md).

    python benchmarks/bench_driver.py [--rates 1000,500] [--latencies 0,0.001]
        [--gains low,baseline,high] [--duration 10] [--variant NAME=P=V,... ...]
    python benchmarks/bench_driver.py --offline [VARIANT ...] [--gains ...]   # no DDS

The driver rate is ``timing.publish_rate``: ``arm_sim`` publishes its joint states at that rate
and the side commands once per state. A ``--variant`` sets parameters of the ``/master`` and
``/slave`` sections (``driver_prediction_lead=-1.0`` turns the state prediction off,
``driver_command=impedance`` sends the law instead of the torque); the first column names it.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_ros import CONFIG, DriverOptions, run, sampled_loop

from teleop_core.config import TeleopConfig, load_config
from teleop_core.report import scan_bag

LOCK = Path('/tmp/teleop-dds.lock')
TRANSIENT_S = 1.0
"""Samples before this scenario time are the transient, left out of the saturation share."""


@dataclass(frozen=True)
class Row:
    """One run of the table."""

    arm: str
    rate_hz: float | None
    latency_s: float | None
    gains: str
    certified: str
    rms_tau: float
    rms_rel_sim: float | None
    sat_share: float
    mean_e1: float
    settling: float | None
    cpu_cores: float
    load: float
    holds: int
    """Times a side entered its hold (link or measurements lost), both sides."""
    stale: int
    """Measurements a driver-mode side refused (stale, mostly), both sides."""


def certified(config: TeleopConfig, path: Path, rate_hz: float | None,
              latency_s: float | None) -> str:
    """'yes' / 'no': what the launcher's gate decides for this combination.

    The gate itself (``teleop_bringup.gate.certify_config``): for the effort command the sampled
    driver certificate at ``timing.publish_rate`` with ``driver.latency`` plus the added latency,
    for the impedance command and in sim mode the continuous certificate.
    """
    from teleop_bringup.gate import certify_config, driver_command

    arm = 'sim' if rate_hz is None else 'driver'
    gate = certify_config(config, arm, latency_s or 0.0, driver_command(path))
    return 'yes' if gate.certified else 'no'


def saturation_share(bag: Path, limit: float, after_s: float = TRANSIENT_S) -> float:
    """Share of the joint-state samples after ``after_s`` with any joint torque at the limit."""
    series = scan_bag(bag, series=True, max_points=10**7).series
    assert series is not None
    a = series.arrays()
    keep = a['t'] >= after_s
    tau = np.hstack((a['tau_master'], a['tau_slave']))[keep]
    if not len(tau):
        return float('nan')
    return float(np.mean(np.any(np.abs(tau) >= limit * (1.0 - 1e-9), axis=1)))


@contextmanager
def dds_lock() -> Iterator[None]:
    """Hold the machine's DDS-run lock (shared with ``flock /tmp/teleop-dds.lock``)."""
    with LOCK.open('a') as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def side_config(base: Path, side_params: dict[str, Any], tmp: Path) -> Path:
    """A copy of ``base`` with ``side_params`` set in the /master and /slave sections."""
    if not side_params:
        return base
    doc = yaml.safe_load(base.read_text())
    for node in ('/master', '/slave'):
        doc.setdefault(node, {}).setdefault('ros__parameters', {}).update(side_params)
    out = tmp / 'config.yaml'
    out.write_text(yaml.safe_dump(doc, sort_keys=False))
    return out


class Bench:
    """Runs the grid; one ROS domain per run, cycling over the checkout's range.

    The DDS lock is held over one preset's runs (a few minutes), not the whole grid, so that
    other checkouts' runs get their turn in between.
    """

    def __init__(self, args: argparse.Namespace):
        self.args = args
        self.tmp = Path(tempfile.mkdtemp(prefix='bench-driver-'))
        self.variants: dict[str, Path] = {}
        for spec in args.variant or ['effort=']:
            name, _, params = spec.partition('=')
            folder = self.tmp / name
            folder.mkdir()
            pairs = dict(_parse_assignment(p) for p in params.split(',') if p)
            self.variants[name] = side_config(args.config, pairs, folder)
        self.domains = iter(range(args.domain_first, args.domain_last + 1))
        self.sim_rms: dict[str, float] = {}

    def _domain(self) -> int:
        try:
            return next(self.domains)
        except StopIteration:
            self.domains = iter(range(self.args.domain_first, self.args.domain_last + 1))
            return next(self.domains)

    def one(self, gains: str, variant: str, rate: float | None, latency: float | None) -> Row:
        """Run one combination (rate None: the sim-mode reference) and measure it."""
        a = self.args
        path = self.variants[variant]
        # Named, because the launcher looks for the profile beside --config, which may be a
        # temporary copy here.
        extra = ['--force', '--dds-profile', str(a.config.resolve().parent / 'fastdds.xml')]
        if rate is not None:
            extra += ['--set', f'timing.publish_rate={float(rate)!r}']
        config = load_config(path, gains=gains, overrides=(
            None if rate is None else {'timing.publish_rate': float(rate)}))
        load = os.getloadavg()[0]
        rep = run(a.duration, gains, 'sim' if rate is None else 'driver', latency or 0.0,
                  domain=self._domain(), extra=extra, config=path)
        m = rep['metrics']
        rms = float(m['rms_tau_m1'])
        if rate is None:
            self.sim_rms[gains] = rms
        ref = self.sim_rms.get(gains)
        bag = Path(rep['bag'])
        return Row('sim' if rate is None else variant, rate, latency, gains,
                   certified(config, path, rate, latency), rms, None if ref is None else rms / ref,
                   saturation_share(bag, config.controller.torque_limit),
                   float(m['mean_abs_e1']), m['settling_time'],
                   float(sum(rep['steady_cpu'].values())), load, *_holds_and_refusals(rep))

    def grid(self) -> Iterator[Row]:
        """Per preset: the sim reference, then every variant's driver combinations."""
        a = self.args
        for gains in a.gains:
            with dds_lock():
                if not a.no_sim:
                    yield self.one(gains, next(iter(self.variants)), None, None)
                for variant in self.variants:
                    for rate in a.rates:
                        for latency in a.latencies:
                            yield self.one(gains, variant, rate, latency)


def _holds_and_refusals(rep: dict[str, Any]) -> tuple[int, int]:
    """(hold transitions, refused measurements) of both sides in a run report."""
    sides = [rep['nodes'][s] for s in ('master', 'slave')]
    holds = sum(1 for n in sides for _, mode in n['safety']['transitions'] if mode == 'hold')
    return holds, sum(n['refused']['by_input'].get('joint_states', 0) for n in sides)


def _parse_assignment(text: str) -> tuple[str, Any]:
    name, sep, value = text.partition('=')
    if not sep:
        raise argparse.ArgumentTypeError(f'expected NAME=VALUE, got {text!r}')
    return name, yaml.safe_load(value)


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.split(',') if x]


HEADER = (f"{'arm':9s} {'rate Hz':>7s} {'lat ms':>6s} {'gains':8s} {'cert':>4s} "
          f"{'rms tau':>7s} {'/sim':>5s} {'sat>1s':>6s} {'mean|e1|':>8s} {'settle':>6s} "
          f"{'cpu':>4s} {'load':>4s} {'holds':>5s} {'stale':>5s}")


def format_row(r: Row) -> str:
    """One line of the table."""
    rate = '-' if r.rate_hz is None else f'{r.rate_hz:.0f}'
    lat = '-' if r.latency_s is None else f'{r.latency_s * 1e3:.1f}'
    rel = '-' if r.rms_rel_sim is None else f'{r.rms_rel_sim:.2f}'
    settle = 'none' if r.settling is None else f'{r.settling:.2f}'
    return (f'{r.arm:9s} {rate:>7s} {lat:>6s} {r.gains:8s} {r.certified:>4s} '
            f'{r.rms_tau:7.1f} {rel:>5s} {r.sat_share:6.3f} {r.mean_e1:8.4f} {settle:>6s} '
            f'{r.cpu_cores:4.2f} {r.load:4.1f} {r.holds:5d} {r.stale:5d}')


M_MIN = 0.065
"""kg m^2: the smallest eigenvalue of the folded inertia that the sampling limit
h < 2 M_MIN / k of docs/driver.md stands for (1.3 ms at k = 100)."""

OFFLINE_VARIANTS = {
    'effort': DriverOptions(),
    'effort+predict': DriverOptions(predict=True),
    'effort+predict-mid': DriverOptions(predict=True, mid_hold=True),
    'effort+predict+k-cap': DriverOptions(predict=True),  # k_cap set per rate and latency
    'impedance': DriverOptions(command='impedance'),
    'impedance+extrapolate': DriverOptions(command='impedance', extrapolate=True),
}
"""What the offline table compares (DriverOptions); 'k-cap' clips k at M_MIN / (h + L)."""


def offline_table(variants: list[str], gains_list: list[str], duration: float) -> None:
    """The driver options offline (no DDS): command period x latency, 4 kHz as the reference."""
    print(f'offline driver loop (no DDS), {duration:g} s; sat = share of samples after 1 s with '
          'a torque at the limit')
    print(f"{'variant':22s} {'gains':8s} {'Hz':>5s} {'lat ms':>6s} {'rms tau':>7s} {'sat':>5s} "
          f"{'mean|e1|':>8s}")
    for gains in gains_list:
        for name in variants:
            for every, lat in ((1, 0), (4, 0), (4, 4), (4, 8)):
                opts = OFFLINE_VARIANTS[name]
                if name.endswith('k-cap'):
                    opts = DriverOptions(predict=True, k_cap=M_MIN / ((every + lat) * 0.25e-3))
                m, sat = sampled_loop(gains, every, lat, duration, opts)
                print(f'{name:22s} {gains:8s} {4000 / every:5.0f} {lat * 0.25:6.2f} '
                      f'{m.rms_tau_m1:7.1f} {sat:5.3f} {m.mean_abs_e1:8.4f}', flush=True)


def main() -> None:
    """Command line."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--config', type=Path, default=CONFIG)
    p.add_argument('--rates', type=_floats, default=[1000.0, 500.0],
                   help='driver rates, Hz (timing.publish_rate; 1 / (rate dt) an integer)')
    p.add_argument('--latencies', type=_floats, default=[0.0, 0.001],
                   help="added command latency of the arm_sim nodes, s")
    p.add_argument('--gains', type=lambda s: s.split(','), default=['low', 'baseline', 'high'])
    p.add_argument('--duration', type=float, default=10.0)
    p.add_argument('--variant', action='append', metavar='NAME=[P=V,...]',
                   help="a named set of /master and /slave parameters, e.g. "
                   "'impedance=driver_command=impedance' (repeatable; default 'effort=')")
    p.add_argument('--no-sim', action='store_true', help='skip the sim-mode reference runs')
    p.add_argument('--domain-first', type=int, default=150)
    p.add_argument('--domain-last', type=int, default=169)
    p.add_argument('--json', type=Path, help='also write the rows here (JSON lines)')
    p.add_argument('--offline', nargs='*', metavar='VARIANT', choices=list(OFFLINE_VARIANTS),
                   help='instead: the offline table of these driver options (default all)')
    args = p.parse_args()
    if args.offline is not None:
        offline_table(args.offline or list(OFFLINE_VARIANTS), args.gains, 8.0)
        return
    print(f'driver path over DDS, {args.duration:g} s runs, config {args.config}, variants '
          f'{args.variant or ["effort="]}; load = 1-min load average before '
          'the run, cpu = steady-state cores of the nodes, holds = hold entries of both sides, '
          'stale = measurements they refused', flush=True)
    print(HEADER, flush=True)
    for row in Bench(args).grid():
        print(format_row(row), flush=True)
        if args.json:
            with args.json.open('a') as f:
                f.write(json.dumps(asdict(row)) + '\n')


if __name__ == '__main__':
    main()
