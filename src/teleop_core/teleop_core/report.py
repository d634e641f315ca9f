"""Metrics, series and CSV exports computed from a recorded bag alone, in one streaming pass.

Works on bags of distributed runs (the recorder) and of offline runs (``teleop-sim --bag``): both
hold the topics of :data:`teleop_core.topics.RUN_TOPICS`. Memory does not grow with the bag's
length: metrics are running sums, delays go into a sparse 1-us histogram, joint states of the two
sides are paired by stamp with a bounded look-behind, and plot series are decimated to a fixed
number of points chosen from the message counts before reading.

The delay each remote sample is measured against is the one in force when it arrived: the run's
configured delays (the bag's metadata), then every change the channel recorded on
:data:`teleop_core.topics.DELAY_TOPIC` (:class:`teleop_core.delay_changes.DelaySchedule`).
"""

from __future__ import annotations

import csv
import math
from collections import Counter, deque
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from teleop_core.bag import BagInfo, BagReader, BagReadError, stamp_ns
from teleop_core.delay_changes import DelayChange, DelayChangeError, DelaySchedule, line_feeding
from teleop_core.metrics import GainMetrics, GainMetricsAccumulator
from teleop_core.run_signals import RunSignals, run_title
from teleop_core.topics import (
    CONTROLLER_STATE_FIELDS,
    CUSTOM_A,
    CUSTOM_BACKWARD_DELAY,
    CUSTOM_CERTIFIED,
    CUSTOM_DURATION,
    CUSTOM_FORWARD_DELAY,
    CUSTOM_GAINS,
    CUSTOM_K,
    CUSTOM_LEAD,
    CUSTOM_SOURCE,
    CUSTOM_START_NS,
    DELAY_TOPIC,
)

__all__ = ['LATE_MS', 'BagReport', 'DelayStats', 'DelaysInForce', 'Series', 'export_csv',
           'scan_bag']

LATE_MS = 1.0
"""A remote sample arriving more than this after stamp + the delay in force counts as late."""

SIDES = ('master', 'slave')
_CHUNK = 4096
_SAT, _THETA, _D_HAT = (CONTROLLER_STATE_FIELDS.index(f) for f in ('saturated', 'theta_hat',
                                                                 'd_hat'))


class _Histogram:
    """Sparse histogram with 1 us bins: exact to 1 us, memory bounded by the spread of values."""

    def __init__(self) -> None:
        self.bins: Counter[int] = Counter()
        self.count = 0

    def add(self, value_ns: int) -> None:
        self.bins[round(value_ns / 1000)] += 1
        self.count += 1

    def quantile(self, q: float) -> float:
        target = q * (self.count - 1)
        seen = 0
        for us in sorted(self.bins):
            seen += self.bins[us]
            if seen > target:
                return us * 1e-3
        return max(self.bins) * 1e-3


@dataclass(frozen=True)
class DelayStats:
    """Delivered delay of one direction, from remote_state stamps and bag times, ms."""

    count: int
    median_ms: float | None
    p99_ms: float | None
    max_ms: float | None
    min_ms: float | None


@dataclass
class Series:
    """Decimated time series for the figures (t in s from the first joint-state stamp)."""

    t: list[float] = field(default_factory=list)
    q_master: list[tuple[float, float]] = field(default_factory=list)
    q_slave: list[tuple[float, float]] = field(default_factory=list)
    tau_master: list[tuple[float, float]] = field(default_factory=list)
    tau_slave: list[tuple[float, float]] = field(default_factory=list)
    estimates: dict[str, list[tuple[float, float, float]]] = field(
        default_factory=lambda: {s: [] for s in SIDES})
    operator: list[tuple[float, float]] = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        """The series as numpy arrays."""
        out = {'t': np.asarray(self.t), 'q_master': np.asarray(self.q_master).reshape(-1, 2),
               'q_slave': np.asarray(self.q_slave).reshape(-1, 2),
               'tau_master': np.asarray(self.tau_master).reshape(-1, 2),
               'tau_slave': np.asarray(self.tau_slave).reshape(-1, 2),
               'operator': np.asarray(self.operator).reshape(-1, 2)}
        for s in SIDES:
            out[f'estimates_{s}'] = np.asarray(self.estimates[s]).reshape(-1, 3)
        return out


@dataclass
class BagReport:
    """Everything :func:`scan_bag` found.

    ``error`` is set when the bag could not be read to its end; the rest is what was readable.
    """

    info: BagInfo
    metrics: GainMetrics | None
    delays: dict[str, DelayStats]
    joint_states: dict[str, dict[str, int | float | None]]
    remote_lost: dict[str, int]
    remote_reordered: dict[str, int]
    saturation_share: dict[str, float | None]
    series: Series | None
    error: str | None = None
    lateness: dict[str, DelayStats] = field(default_factory=dict)
    """Arrival minus stamp minus the delay in force then, per direction (``to_<side>``)."""
    late: dict[str, int] = field(default_factory=dict)
    """Remote samples later than :data:`LATE_MS` against the delay in force, per side."""
    delay_changes: list[dict[str, Any]] = field(default_factory=list)
    """The channel's delay records (start and accepted changes), in bag order."""

    def title(self) -> str:
        """Figure title naming the run's configuration, from the bag's metadata and delays."""
        c = self.info.custom

        def num(key: str) -> float | None:
            try:
                return float(c[key])
            except (KeyError, ValueError):
                return None
        t_m = num(CUSTOM_FORWARD_DELAY)
        t_s = num(CUSTOM_BACKWARD_DELAY)
        if t_m is None and self.delays['to_slave'].median_ms is not None:
            t_m = round(self.delays['to_slave'].median_ms * 1e-3, 4)
        if t_s is None and self.delays['to_master'].median_ms is not None:
            t_s = round(self.delays['to_master'].median_ms * 1e-3, 4)
        extra = [c.get(CUSTOM_SOURCE, 'recorded run')]
        if CUSTOM_CERTIFIED in c:
            extra.append(f'certified: {c[CUSTOM_CERTIFIED]}')
        return run_title(c.get(CUSTOM_GAINS, '?'), num(CUSTOM_K), num(CUSTOM_A), t_m, t_s,
                         ', '.join(extra))

    def signals(self) -> RunSignals:
        """The decimated series as the figures take them.

        :raises ValueError: the report was scanned without ``series=True``.
        """
        if self.series is None:
            raise ValueError('scan the bag with series=True to plot it')
        a = self.series.arrays()
        gains = self.info.custom.get(CUSTOM_GAINS, '?')
        source = self.info.custom.get(CUSTOM_SOURCE, Path(self.info.path).name)
        return RunSignals(title=self.title(), label=f'{gains} ({source})',
                          t=a['t'], q_master=a['q_master'], q_slave=a['q_slave'],
                          tau_master=a['tau_master'], tau_slave=a['tau_slave'],
                          estimates_master=a['estimates_master'],
                          estimates_slave=a['estimates_slave'], operator=a['operator'])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready view with the documented keys."""
        return {
            'bag': self.info.path,
            'metrics': None if self.metrics is None else self.metrics.to_dict(),
            'delay': {k: v.__dict__ for k, v in self.delays.items()},
            'joint_states': self.joint_states,
            'remote_lost': self.remote_lost,
            'remote_reordered': self.remote_reordered,
            'saturation_share': self.saturation_share,
            'lateness': {k: v.__dict__ for k, v in self.lateness.items()},
            'late': self.late, 'delay_changes': self.delay_changes,
            'custom': dict(self.info.custom),
            'error': self.error,
        }


class DelaysInForce:
    """The delay in force on the line to each side over a run, from the bag.

    :param custom: the bag's custom_data (the configured delays: the initial ones, less the
        reconstruction's lead: what the lines delivered).
    """

    def __init__(self, custom: dict[str, str]):
        self.lines: dict[str, DelaySchedule | None] = {}
        lead = custom.get(CUSTOM_LEAD, '0')
        for side, key in (('slave', CUSTOM_FORWARD_DELAY), ('master', CUSTOM_BACKWARD_DELAY)):
            try:
                self.lines[side] = DelaySchedule(round((float(custom[key]) - float(lead)) * 1e9))
            except (KeyError, ValueError):
                self.lines[side] = None  # known from the channel's start record, if any
        self.changes: list[dict[str, Any]] = []

    def record(self, values: dict[str, str]) -> None:
        """A record of the channel's delay topic.

        :raises DelayChangeError: a malformed record.
        """
        change = DelayChange.from_values(values)
        self.changes.append(change.__dict__)
        side = 'slave' if change.line == line_feeding('slave') else 'master'
        new_ns = round(change.line_new_s * 1e9)
        schedule = self.lines[side]
        if schedule is None:
            self.lines[side] = DelaySchedule(new_ns)
        else:
            schedule.add(change.time_ns, new_ns)

    def lateness_ns(self, side: str, stamp: int, arrival: int) -> int | None:
        """How much later than stamp + the delay then in force a sample reached ``side``."""
        schedule = self.lines[side]
        return None if schedule is None else arrival - stamp - schedule.at(arrival)


class _Pairing:
    """Pairs master and slave joint states by stamp, in order, with bounded memory."""

    def __init__(self, acc: GainMetricsAccumulator, series: Series | None, stride: int,
                 window: tuple[int, int] | None):
        self.pending: dict[str, deque[tuple[int, Any]]] = {s: deque() for s in SIDES}
        self.acc = acc
        self.series = series
        self.stride = stride
        self.window = window
        self.t0: int | None = None if window is None else window[0]
        self.paired = 0
        self.buf: list[tuple[float, float, float, float, float, float, float, float, float]] = []

    def add(self, side: str, ns: int, msg: Any) -> None:
        other = 'slave' if side == 'master' else 'master'
        queue = self.pending[other]
        while queue and queue[0][0] < ns:
            queue.popleft()  # never paired: the other side lost its sample
        if queue and queue[0][0] == ns:
            _, omsg = queue.popleft()
            m, s = (msg, omsg) if side == 'master' else (omsg, msg)
            self._emit(ns, m, s)
        else:
            self.pending[side].append((ns, msg))
            if len(self.pending[side]) > 100_000:
                self.pending[side].popleft()

    def _emit(self, ns: int, m: Any, s: Any) -> None:
        if self.window is not None and not self.window[0] <= ns <= self.window[1]:
            return
        if self.t0 is None:
            self.t0 = ns
        t = (ns - self.t0) * 1e-9
        pm, ps, em, es = m.position, s.position, m.effort, s.effort
        self.buf.append((t, pm[0], pm[1], ps[0], ps[1], em[0], em[1], es[0], es[1]))
        if len(self.buf) >= _CHUNK:
            self.flush()

    def flush(self) -> None:
        if not self.buf:
            return
        a = np.asarray(self.buf)
        self.buf.clear()
        self.acc.update(a[:, 0], a[:, 1:3], a[:, 3:5], a[:, 5:7])
        if self.series is not None:
            start = (-self.paired) % self.stride
            for row in a[start::self.stride]:
                self.series.t.append(float(row[0]))
                self.series.q_master.append((row[1], row[2]))
                self.series.q_slave.append((row[3], row[4]))
                self.series.tau_master.append((row[5], row[6]))
                self.series.tau_slave.append((row[7], row[8]))
        self.paired += a.shape[0]


class _Grid:
    """Loss and order of one joint-state stream, from its stamps."""

    def __init__(self) -> None:
        self.count = 0
        self.first: int | None = None
        self.last: int | None = None
        self.steps: Counter[int] = Counter()
        self.reordered = 0

    def add(self, ns: int) -> None:
        if self.last is not None:
            if ns <= self.last:
                self.reordered += 1
                return
            self.steps[ns - self.last] += 1
        else:
            self.first = ns
        self.last = ns
        self.count += 1

    def summary(self, start: int | None) -> dict[str, int | float | None]:
        """Counts; ``missing_at_start``: samples between ``start`` and the first one recorded."""
        if self.count < 2 or self.first is None or self.last is None:
            return {'count': self.count, 'period_ms': None, 'lost': 0,
                    'reordered': self.reordered, 'missing_at_start': 0}
        period = self.steps.most_common(1)[0][0]
        expected = (self.last - self.first) // period + 1
        missing = max(0, (self.first - start) // period) if start is not None else 0
        return {'count': self.count, 'period_ms': period * 1e-6,
                'lost': int(expected - self.count), 'reordered': self.reordered,
                'missing_at_start': int(missing)}


def _decimation(info: BagInfo, max_points: int, *topics: str) -> int:
    counts = {t.name.lstrip('/'): t.count for t in info.topics}
    n = max(counts.get(t, 0) for t in topics)
    return max(1, math.ceil(n / max_points)) if max_points > 0 else 1


class _Scanner:
    """The per-message work of :func:`scan_bag`, by topic kind."""

    def __init__(self, info: BagInfo, series: bool, max_points: int,
                 window: tuple[int, int] | None):
        self.series = Series() if series else None
        self.acc = GainMetricsAccumulator()
        self.pairing = _Pairing(self.acc, self.series,
                                _decimation(info, max_points, 'master/joint_states',
                                            'slave/joint_states'), window)
        self.ctrl_stride = _decimation(info, max_points, 'master/controller_state',
                                       'slave/controller_state')
        self.force_stride = _decimation(info, max_points, 'master/operator_force')
        self.force_count = 0
        self.grids = {s: _Grid() for s in SIDES}
        self.delays = {s: _Histogram() for s in SIDES}
        self.sent: dict[str, deque[int]] = {s: deque() for s in SIDES}  # stamps sent *to* s
        self.lost = dict.fromkeys(SIDES, 0)
        self.reordered = dict.fromkeys(SIDES, 0)
        self.last_remote: dict[str, int] = {}
        self.sat = {s: [0, 0] for s in SIDES}
        self.in_force = DelaysInForce(dict(info.custom))
        self.lateness = {s: _Histogram() for s in SIDES}
        self.late = dict.fromkeys(SIDES, 0)
        self.bad_records = 0
        self.last_ns = 0
        self.start = window[0] if window is not None else None

    def joint_states(self, side: str, msg: Any) -> None:
        st = stamp_ns(msg)
        self.grids[side].add(st)
        self.pairing.add(side, st, msg)
        self.sent['slave' if side == 'master' else 'master'].append(st)

    def remote_state(self, side: str, ns: int, msg: Any) -> None:
        st = stamp_ns(msg)
        self.delays[side].add(ns - st)
        late = self.in_force.lateness_ns(side, st, ns)
        if late is not None:
            self.lateness[side].add(late)
            self.late[side] += int(late > LATE_MS * 1e6)
        if side in self.last_remote and st <= self.last_remote[side]:
            self.reordered[side] += 1
        self.last_remote[side] = st
        queue = self.sent[side]
        while queue and queue[0] < st:
            queue.popleft()
            self.lost[side] += 1
        if queue and queue[0] == st:
            queue.popleft()

    def controller_state(self, side: str, msg: Any) -> None:
        data = msg.data
        self.sat[side][0] += int(data[_SAT] > 0.5)
        self.sat[side][1] += 1
        if (self.series is not None and (self.sat[side][1] - 1) % self.ctrl_stride == 0
                and self._in_window_s(float(data[0]))):
            self.series.estimates[side].append(
                (float(data[0]), float(data[_THETA]), float(data[_D_HAT])))

    def operator_force(self, msg: Any) -> None:
        t0 = self.pairing.t0
        self.force_count += 1
        if (self.series is not None and t0 is not None
                and (self.force_count - 1) % self.force_stride == 0):
            t = (stamp_ns(msg) - t0) * 1e-9
            if self._in_window_s(t):
                self.series.operator.append((t, float(msg.wrench.force.x)))

    def _in_window_s(self, t: float) -> bool:
        w = self.pairing.window
        return w is None or 0.0 <= t <= (w[1] - w[0]) * 1e-9

    def feed(self, topic: str, ns: int, msg: Any) -> None:
        self.last_ns = ns
        if topic == DELAY_TOPIC:
            try:
                self.in_force.record({kv.key: kv.value for kv in msg.values})
            except DelayChangeError:
                self.bad_records += 1
            return
        side, _, kind = topic.partition('/')
        if side not in SIDES:
            return
        if kind == 'joint_states':
            self.joint_states(side, msg)
        elif kind == 'remote_state':
            self.remote_state(side, ns, msg)
        elif kind == 'controller_state':
            self.controller_state(side, msg)
        elif kind == 'operator_force':
            self.operator_force(msg)

    def finish(self, info: BagInfo, error: str | None) -> BagReport:
        self.pairing.flush()
        # Losses come from the stamps alone (remote_state): a sample sent before the newest one
        # received, and never received, is lost. What was sent after it was still in flight when
        # the recording ended; the recorder's log time, which can lag, decides nothing.
        return BagReport(
            info=info, metrics=self.acc.result() if self.acc.n >= 2 else None,
            delays={f'to_{s}': _delay_stats(self.delays[s]) for s in SIDES},
            joint_states={s: self.grids[s].summary(self.start) for s in SIDES},
            remote_lost=self.lost, remote_reordered=self.reordered,
            saturation_share={s: (n / total if total else None)
                              for s, (n, total) in self.sat.items()},
            series=self.series, error=error,
            lateness={f'to_{s}': _delay_stats(self.lateness[s]) for s in SIDES},
            late=self.late, delay_changes=self.in_force.changes)


def _window(info: BagInfo) -> tuple[int, int] | None:
    try:
        start = int(info.custom[CUSTOM_START_NS])
        return start, start + round(float(info.custom[CUSTOM_DURATION]) * 1e9)
    except (KeyError, ValueError):
        return None


def scan_bag(path: str | Path, *, series: bool = False, max_points: int = 20_000,
             window: tuple[int, int] | None = None) -> BagReport:
    """Read a run's bag once and compute the report.

    :param series: also collect decimated series for the figures (``max_points`` per signal).
    :param window: stamps [start, end] (ns) of the scenario; gain metrics and series use only
        joint states inside it, with t = 0 at ``start``. Default: the window the recorder stored
        in the bag's metadata (``teleop.start_ns``, ``teleop.duration``), else the whole bag.
    :raises BagError: the bag cannot be opened at all. A bag that breaks off part-way does not
        raise: the report holds what was readable and ``error`` says what went wrong.
    """
    with BagReader(path) as reader:
        info = reader.info()
        scanner = _Scanner(info, series, max_points, window or _window(info))
        error = None
        try:
            for topic, ns, msg in reader.messages():
                scanner.feed(topic, ns, msg)
        except BagReadError as exc:
            error = str(exc)
    return scanner.finish(info, error)


def _delay_stats(h: _Histogram) -> DelayStats:
    if not h.count:
        return DelayStats(0, None, None, None, None)
    return DelayStats(h.count, h.quantile(0.5), h.quantile(0.99), max(h.bins) * 1e-3,
                      min(h.bins) * 1e-3)


def _flatten(prefix: str, value: Any) -> Iterator[tuple[str, Any]]:
    if hasattr(value, '__dataclass_fields__'):
        for name in value.__dataclass_fields__:
            if name == '__msgtype__':
                continue
            yield from _flatten(f'{prefix}.{name}' if prefix else name, getattr(value, name))
    elif isinstance(value, (list, tuple, np.ndarray)):
        for i, item in enumerate(value):
            yield from _flatten(f'{prefix}[{i}]', item)
    else:
        yield prefix, value


def export_csv(path: str | Path, out_dir: str | Path) -> tuple[dict[str, Path], str | None]:
    """One CSV per topic: the bag time in ns, then the flattened message fields.

    Fields are named like ``header.stamp.sec`` and ``position[0]``. Rows are streamed to disk.
    The columns are fixed by a topic's first message (a later message with longer arrays has
    its extra fields left out).

    :returns: the written files by topic, and the read error if the bag broke off part-way.
    :raises BagError: the bag cannot be opened.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, Any] = {}
    writers: dict[str, Any] = {}
    columns: dict[str, list[str]] = {}
    paths: dict[str, Path] = {}
    error = None
    with BagReader(path) as reader:
        try:
            for topic, ns, msg in reader.messages():
                row = dict(_flatten('', msg))
                if topic not in writers:
                    paths[topic] = out / (topic.replace('/', '__') + '.csv')
                    files[topic] = paths[topic].open('w', newline='', encoding='utf-8')
                    columns[topic] = ['bag_time_ns', *row]
                    writers[topic] = csv.writer(files[topic])
                    writers[topic].writerow(columns[topic])
                row['bag_time_ns'] = ns
                writers[topic].writerow([row.get(c, '') for c in columns[topic]])
        except BagReadError as exc:
            error = str(exc)
        finally:
            for f in files.values():
                f.close()
    return paths, error
