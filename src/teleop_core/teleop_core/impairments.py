"""Seeded, reproducible network impairments of the channel: jitter, loss, reordering, drift.

Every sample's fate on a line (lost or not, and the delay it gets on top of the line's base
delay) is a pure function of the seed, the line and the sample's index on its line (index ``i``
is the sample stamped ``start + i P``, P the publish period). The channel node and the offline
simulator both call :func:`line_fates`, so the same seed gives the same sequence in both.

* **Jitter**: zero mean, bounded by ``jitter.bound``: uniform on [-b, b], or a normal of standard
  deviation ``jitter.sigma`` truncated to [-b, b] (inverse CDF, no rejection).
* **Loss**: a Gilbert-Elliott chain, starting in the good state: in each state a sample is lost
  with that state's probability, then the chain moves (good -> bad with ``loss.p_good_bad``, bad
  -> good with ``loss.p_bad_good``). Independent loss is ``p_good_bad = 0`` with ``loss.good = p``.
* **Time-varying delay**: a piecewise-linear offset over scenario time (``profile.times`` and
  ``profile.offsets``, or a trace file of the same two columns, :func:`load_trace`), held
  constant outside its first and last point.
* **Reordering**: off, a sample is never released before the one ahead of it (it waits behind a
  later-due predecessor); on, each sample leaves at its own due time and the receiver, which
  refuses a sample older than the newest it has, drops the overtaken ones (:func:`schedule`).

The random numbers come from a counter-based hash (splitmix64 of seed, line, stream, index), so a
sample's draw does not depend on how many samples were asked for before it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from statistics import NormalDist

import numpy as np

from teleop_core.errors import ConfigError

__all__ = ['DISTRIBUTIONS', 'LINES', 'FateStream', 'Impairment', 'LineFates', 'TraceError',
           'impairment_from_params', 'line_fates', 'load_trace', 'schedule', 'staleness',
           'uniforms']

LINES = ('forward', 'backward')
"""Line index 0: master -> slave (``channel.forward_delay``); 1: slave -> master."""
DISTRIBUTIONS = ('uniform', 'normal')
PREFIX = 'channel.impairment.'

_STREAM_JITTER, _STREAM_LOSS, _STREAM_MOVE = 1, 2, 3
_M64 = np.uint64(0xFFFFFFFFFFFFFFFF)


class TraceError(ConfigError):
    """A delay trace file is unreadable or malformed (the message names the file and row)."""


@dataclass(frozen=True)
class Impairment:
    """The ``channel.impairment.*`` settings, validated; both lines use them (own streams)."""

    seed: int = 0
    distribution: str = 'uniform'
    jitter_bound: float = 0.0
    jitter_sigma: float = 0.005
    p_good_bad: float = 0.0
    p_bad_good: float = 1.0
    loss_good: float = 0.0
    loss_bad: float = 0.0
    reorder: bool = False
    profile_times: tuple[float, ...] = (0.0,)
    profile_offsets: tuple[float, ...] = (0.0,)
    profile_file: str = ''

    @property
    def lossy(self) -> bool:
        """Whether any sample can be lost."""
        return self.loss_good > 0.0 or (self.p_good_bad > 0.0 and self.loss_bad > 0.0)

    @property
    def varying(self) -> bool:
        """Whether any sample's delay differs from the base delay."""
        return self.jitter_bound > 0.0 or any(o != 0.0 for o in self.profile_offsets)

    @property
    def active(self) -> bool:
        """Whether the channel is anything but the constant-delay line."""
        return self.lossy or self.varying

    def to_dict(self) -> dict[str, object]:
        """The settings as plain values (recorded in the bag's custom_data)."""
        return {'seed': self.seed, 'jitter': {'distribution': self.distribution,
                                              'bound_s': self.jitter_bound,
                                              'sigma_s': self.jitter_sigma},
                'loss': {'p_good_bad': self.p_good_bad, 'p_bad_good': self.p_bad_good,
                         'good': self.loss_good, 'bad': self.loss_bad},
                'reorder': self.reorder, 'profile': {
                    'file': self.profile_file, 'times_s': list(self.profile_times),
                    'offsets_s': list(self.profile_offsets)}}


def impairment_from_params(p: Mapping[str, object]) -> Impairment:
    """The :class:`Impairment` of flat, range-checked parameter values (``channel.impairment.*``).

    :raises ConfigError: profile times not increasing or of another length than the offsets, a
        profile given both in the file and in the YAML, or a bad trace file (:class:`TraceError`).
    """
    def f(key: str) -> float:
        value = p[PREFIX + key]
        assert isinstance(value, float)
        return value

    times = _float_tuple(p[PREFIX + 'profile.times'])
    offsets = _float_tuple(p[PREFIX + 'profile.offsets'])
    path = p[PREFIX + 'profile.file']
    assert isinstance(path, str)
    if path:
        if times != (0.0,) or offsets != (0.0,):
            raise ConfigError(f"parameter '{PREFIX}profile.file' = {path!r} and "
                              f"'{PREFIX}profile.times'/'offsets' both give a delay profile; "
                              'leave the times and offsets at [0.0] when a file is given')
        times, offsets = load_trace(path)
    else:
        _check_profile(times, offsets)
    seed, reorder, dist = (p[PREFIX + k] for k in ('seed', 'reorder', 'jitter.distribution'))
    assert isinstance(seed, int)
    assert isinstance(reorder, int)
    assert isinstance(dist, str)
    return Impairment(seed=seed, distribution=dist, jitter_bound=f('jitter.bound'),
                      jitter_sigma=f('jitter.sigma'), p_good_bad=f('loss.p_good_bad'),
                      p_bad_good=f('loss.p_bad_good'), loss_good=f('loss.good'),
                      loss_bad=f('loss.bad'), reorder=bool(reorder), profile_times=times,
                      profile_offsets=offsets, profile_file=path)


def _float_tuple(value: object) -> tuple[float, ...]:
    assert isinstance(value, list)
    return tuple(float(v) for v in value)


def _check_profile(times: Sequence[float], offsets: Sequence[float]) -> None:
    if len(times) != len(offsets):
        raise ConfigError(f"parameter '{PREFIX}profile.offsets' must have as many elements as "
                          f"'{PREFIX}profile.times' ({len(times)}), got {len(offsets)}")
    for i in range(1, len(times)):
        if not times[i] > times[i - 1]:
            raise ConfigError(f"parameter '{PREFIX}profile.times' must be strictly increasing: "
                              f'element {i} = {times[i]:g} s follows {times[i - 1]:g} s')


_TRACE_OFFSET_MAX = 60.0  # s, the range of the delays themselves


def load_trace(path: str | Path) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Read a delay trace: rows ``time_s, offset_s`` (comma or blanks), ``#`` comments.

    The offset is added to the line's base delay at that scenario time, linearly interpolated
    between rows. A first row that is not numeric is a header and skipped.

    :raises TraceError: unreadable, no rows, a row without exactly two numbers, a value not
        finite, a time below 0 or not above the previous one, an offset outside +-60 s; the
        message names the file and the row (1-based line number).
    """
    try:
        text = Path(path).read_text(encoding='utf-8')
    except (OSError, UnicodeDecodeError) as exc:
        raise TraceError(f"delay trace '{path}' cannot be read: {exc}") from exc
    times: list[float] = []
    offsets: list[float] = []
    first = True
    for number, line in enumerate(text.splitlines(), 1):
        body = line.split('#', 1)[0].strip()
        if not body:
            continue
        row = _trace_row(path, number, body, header_allowed=first)
        first = False
        if row is None:
            continue
        t, off = row
        if times and not t > times[-1]:
            raise TraceError(f"delay trace '{path}' row {number}: time {t:g} s is not after the "
                             f'previous row ({times[-1]:g} s); times must increase strictly')
        times.append(t)
        offsets.append(off)
    if not times:
        raise TraceError(f"delay trace '{path}' has no rows (expected 'time_s, offset_s')")
    return tuple(times), tuple(offsets)


def _trace_row(path: str | Path, number: int, body: str, *,
               header_allowed: bool) -> tuple[float, float] | None:
    """One row of a trace file: (time, offset), or None for the header (first row only)."""
    cells = body.replace(',', ' ').split()
    try:
        values = [float(c) for c in cells]
    except ValueError:
        if header_allowed:
            return None
        raise TraceError(f"delay trace '{path}' row {number}: {body!r} is not two numbers "
                         "'time_s, offset_s'") from None
    if len(values) != 2:
        raise TraceError(f"delay trace '{path}' row {number}: expected 2 columns "
                         f"'time_s, offset_s', got {len(values)}: {body!r}")
    t, off = values
    if not (math.isfinite(t) and math.isfinite(off)):
        raise TraceError(f"delay trace '{path}' row {number}: values must be finite, got {body!r}")
    if t < 0.0:
        raise TraceError(f"delay trace '{path}' row {number}: time {t:g} s is negative")
    if abs(off) > _TRACE_OFFSET_MAX:
        raise TraceError(f"delay trace '{path}' row {number}: offset {off:g} s is out of range "
                         f'[-{_TRACE_OFFSET_MAX:g}, {_TRACE_OFFSET_MAX:g}] s')
    return t, off


@dataclass(frozen=True)
class LineFates:
    """Fates of samples ``first .. first + n - 1`` of one line."""

    first: int
    lost: np.ndarray
    """bool, True: the channel drops the sample."""
    extra_ns: np.ndarray
    """int64, delay on top of the base delay (profile + jitter); the delay is clipped at 0."""


def _mix(x: np.ndarray) -> np.ndarray:
    """splitmix64's finalizer on uint64 (wrapping arithmetic)."""
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    out: np.ndarray = x ^ (x >> np.uint64(31))
    return out


def uniforms(seed: int, line: int, stream: int, index: np.ndarray) -> np.ndarray:
    """Uniform draws on [0, 1) keyed by (seed, line, stream, sample index), independent of order."""
    key = _mix(np.array([(seed << 8) | (line << 4) | stream], dtype=np.uint64)
               + np.uint64(0x9E3779B97F4A7C15))
    with np.errstate(over='ignore'):
        x = _mix(key + (index.astype(np.uint64) + np.uint64(1)) * np.uint64(0x9E3779B97F4A7C15))
    return (x >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


def _jitter(imp: Impairment, u: np.ndarray) -> np.ndarray:
    b = imp.jitter_bound
    if b <= 0.0:
        return np.zeros(u.size)
    if imp.distribution == 'uniform':
        return (2.0 * u - 1.0) * b
    nd = NormalDist(0.0, imp.jitter_sigma)
    lo, hi = nd.cdf(-b), nd.cdf(b)
    return np.array([nd.inv_cdf(lo + (hi - lo) * x) for x in u.tolist()])


def _gilbert_elliott(u_loss: np.ndarray, u_move: np.ndarray, p_gb: float, p_bg: float,
                     loss_good: float, loss_bad: float, bad0: bool) -> tuple[np.ndarray, bool]:
    """Losses of a Gilbert-Elliott chain starting in state ``bad0``, and the state after them.

    Plain Python (about 1 us per sample): the configuration loader imports this module, and must
    not pull in the compiler.
    """
    lost = np.zeros(u_loss.size, dtype=np.bool_)
    bad = bad0
    for i, (ul, um) in enumerate(zip(u_loss.tolist(), u_move.tolist(), strict=True)):
        lost[i] = ul < (loss_bad if bad else loss_good)
        bad = um >= p_bg if bad else um < p_gb
    return lost, bad


class FateStream:
    """Fates of one line in index order, extended on demand (the chain's state is carried).

    :param imp: the settings.
    :param line: 0 forward, 1 backward.
    :param period_ns: the publish period P (sample ``i`` is at scenario time ``i P``).
    :param block: samples computed per extension.
    """

    def __init__(self, imp: Impairment, line: int, period_ns: int, block: int = 4096):
        self.imp, self.line, self.period_ns, self._block = imp, line, period_ns, block
        self._lost = np.zeros(0, dtype=np.bool_)
        self._extra = np.zeros(0, dtype=np.int64)
        self._bad = False

    def fate(self, index: int) -> tuple[bool, int]:
        """(lost, extra delay ns) of sample ``index`` (>= 0)."""
        while index >= self._lost.size:
            self._extend(self._block)
        return bool(self._lost[index]), int(self._extra[index])

    def take(self, n: int) -> LineFates:
        """The fates of samples 0 .. n - 1."""
        if n > self._lost.size:
            self._extend(n - self._lost.size)
        return LineFates(0, self._lost[:n].copy(), self._extra[:n].copy())

    def _extend(self, n: int) -> None:
        imp, first = self.imp, self._lost.size
        idx = np.arange(first, first + n, dtype=np.int64)
        if imp.lossy:
            lost, self._bad = _gilbert_elliott(
                uniforms(imp.seed, self.line, _STREAM_LOSS, idx),
                uniforms(imp.seed, self.line, _STREAM_MOVE, idx), imp.p_good_bad,
                imp.p_bad_good, imp.loss_good, imp.loss_bad, self._bad)
        else:
            lost = np.zeros(n, dtype=np.bool_)
        t = idx * (self.period_ns * 1e-9)
        extra = np.interp(t, imp.profile_times, imp.profile_offsets)
        extra += _jitter(imp, uniforms(imp.seed, self.line, _STREAM_JITTER, idx))
        self._lost = np.concatenate([self._lost, lost])
        self._extra = np.concatenate([self._extra, np.round(extra * 1e9).astype(np.int64)])


def line_fates(imp: Impairment, line: int, n: int, period_ns: int) -> LineFates:
    """The fates of the first ``n`` samples of ``line`` (see the module docstring)."""
    return FateStream(imp, line, period_ns).take(n)


def schedule(fates: LineFates, base_delay_ns: int, period_ns: int, *,
             reorder: bool) -> tuple[np.ndarray, np.ndarray]:
    """Which samples the receiver takes, and when they are released (ns of scenario time).

    Sample ``i`` is due at ``i P + max(0, T + extra_i)``. Without reordering the channel releases
    it no earlier than the sample ahead of it (a running maximum); with reordering it leaves at
    its own due time and the receiver drops it when a later sample was released strictly before
    it. Returns (kept: bool array, release_ns: int64 array); the kept releases never decrease.
    """
    n = fates.lost.size
    stamps = (np.arange(n, dtype=np.int64) + fates.first) * period_ns
    due = stamps + np.maximum(0, base_delay_ns + fates.extra_ns)
    kept = ~fates.lost
    if not reorder:
        release = due.copy()
        release[~kept] = np.iinfo(np.int64).min
        release = np.maximum.accumulate(release)
        return kept, np.where(kept, release, due)
    big = np.iinfo(np.int64).max
    masked = np.where(kept, due, big)
    # Earliest release among the samples after i; i is overtaken when that is strictly earlier.
    later_min = np.minimum.accumulate(masked[::-1])[::-1]
    later_min = np.concatenate([later_min[1:], [big]])
    kept_now: np.ndarray = kept & (due <= later_min)
    return kept_now, due


def staleness(kept: np.ndarray, release: np.ndarray, period_ns: int,
              limit_ns: int) -> tuple[int, int]:
    """The receiver's view of a schedule: the oldest its newest sample gets, and the outages.

    Just before each delivery the newest sample held is the previous kept one; its age then is
    the largest in between. Returns (largest age ns, number of deliveries that ended an age
    above ``limit_ns``: the times a side's staleness watchdog, ``delay + safety.remote_timeout``,
    would have held).
    """
    idx = np.flatnonzero(kept)
    if idx.size < 2:
        return 0, 0
    ages = release[idx[1:]] - idx[:-1].astype(np.int64) * period_ns
    return int(ages.max()), int(np.count_nonzero(ages > limit_ns))
