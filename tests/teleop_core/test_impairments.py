"""Seeded impairments: reproducible fates, the distributions, the release rule, the trace file."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from teleop_core.config import TeleopConfig
from teleop_core.errors import ConfigError
from teleop_core.impairments import (
    FateStream,
    Impairment,
    LineFates,
    TraceError,
    line_fates,
    load_trace,
    schedule,
    staleness,
)

MS = 1_000_000
P = 1 * MS
LOSSY = Impairment(seed=7, jitter_bound=0.01, loss_good=0.05)


def test_the_same_seed_gives_the_same_fates_and_another_seed_others() -> None:
    a, b = line_fates(LOSSY, 0, 5000, P), line_fates(LOSSY, 0, 5000, P)
    assert np.array_equal(a.lost, b.lost)
    assert np.array_equal(a.extra_ns, b.extra_ns)
    other = line_fates(replace(LOSSY, seed=8), 0, 5000, P)
    assert not np.array_equal(a.lost, other.lost)
    assert not np.array_equal(a.extra_ns, other.extra_ns)
    back = line_fates(LOSSY, 1, 5000, P)
    assert not np.array_equal(a.extra_ns, back.extra_ns)  # each line draws its own stream


@pytest.mark.parametrize('block', [1, 7, 4096])
def test_a_sample_fate_does_not_depend_on_how_the_samples_were_asked_for(block: int) -> None:
    """The channel asks sample by sample, the simulator for the whole run: same fates."""
    imp = replace(LOSSY, p_good_bad=0.02, p_bad_good=0.2, loss_bad=0.8)
    whole = line_fates(imp, 1, 3000, P)
    stream = FateStream(imp, 1, P, block=block)
    got = [stream.fate(i) for i in range(3000)]
    assert [g[0] for g in got] == whole.lost.tolist()
    assert [g[1] for g in got] == whole.extra_ns.tolist()


@pytest.mark.parametrize('distribution', ['uniform', 'normal'])
def test_jitter_is_bounded_and_centred(distribution: str) -> None:
    imp = Impairment(seed=3, distribution=distribution, jitter_bound=0.01, jitter_sigma=0.004)
    extra = line_fates(imp, 0, 50_000, P).extra_ns * 1e-9
    assert np.all(np.abs(extra) <= 0.01 + 1e-9)
    assert abs(extra.mean()) < 2e-4
    assert np.abs(extra).max() > 0.009  # the bound is reached, not just respected
    spread = extra.std()
    if distribution == 'uniform':
        assert spread == pytest.approx(0.01 / np.sqrt(3), rel=0.03)
    else:
        assert 0.0030 < spread < 0.0040  # sigma 4 ms, truncated at 2.5 sigma
    assert not line_fates(replace(imp, jitter_bound=0.0), 0, 100, P).extra_ns.any()


def test_independent_loss_has_its_rate() -> None:
    lost = line_fates(Impairment(seed=1, loss_good=0.05), 0, 100_000, P).lost
    assert lost.mean() == pytest.approx(0.05, abs=0.005)
    assert not line_fates(Impairment(seed=1), 0, 1000, P).lost.any()


def test_burst_loss_has_the_chain_s_rate_and_burst_length() -> None:
    """Gilbert-Elliott: stationary bad share p_gb / (p_gb + p_bg), bursts 1 / p_bg long."""
    imp = Impairment(seed=2, p_good_bad=0.01, p_bad_good=0.1, loss_bad=1.0)
    lost = line_fates(imp, 0, 200_000, P).lost
    assert lost.mean() == pytest.approx(0.01 / 0.11, rel=0.1)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], lost.astype(int), [0]])))
    bursts = edges[1::2] - edges[0::2]
    assert bursts.mean() == pytest.approx(10.0, rel=0.1)
    independent = line_fates(Impairment(seed=2, loss_good=lost.mean()), 0, 200_000, P).lost
    edges = np.flatnonzero(np.diff(np.concatenate([[0], independent.astype(int), [0]])))
    assert (edges[1::2] - edges[0::2]).mean() < 1.2  # the same rate without bursts


def test_the_profile_is_interpolated_and_held_outside() -> None:
    imp = Impairment(profile_times=(1.0, 2.0), profile_offsets=(0.0, 0.1))
    extra = line_fates(imp, 0, 3000, P).extra_ns
    assert extra[0] == 0
    assert extra[1000] == 0
    assert extra[1500] == 50 * MS
    assert extra[2000] == 100 * MS
    assert extra[2999] == 100 * MS


def _fates(extra_ms: list[float], lost: list[bool] | None = None) -> LineFates:
    n = len(extra_ms)
    return LineFates(0, np.array(lost or [False] * n),
                     np.round(np.array(extra_ms) * MS).astype(np.int64))


def test_without_reordering_a_sample_waits_for_the_one_ahead() -> None:
    kept, release = schedule(_fates([5.0, 0.0, 0.0, -3.0]), 10 * MS, P, reorder=False)
    assert kept.all()
    # Own due times 15, 11, 12, 10 ms: the later ones wait for the first.
    assert release.tolist() == [15 * MS, 15 * MS, 15 * MS, 15 * MS]
    kept, release = schedule(_fates([0.0, 0.0], [True, False]), 10 * MS, P, reorder=False)
    assert kept.tolist() == [False, True]
    assert release[1] == 11 * MS


def test_with_reordering_an_overtaken_sample_is_dropped() -> None:
    kept, release = schedule(_fates([5.0, 0.0, 4.0, 0.0]), 10 * MS, P, reorder=True)
    # Due 15, 11, 16, 13 ms: 0 is overtaken by 1, 2 by 3; 1 and 3 arrive at their own time.
    assert kept.tolist() == [False, True, False, True]
    assert release[kept].tolist() == [11 * MS, 13 * MS]
    kept, _ = schedule(_fates([1.0, 0.0]), 10 * MS, P, reorder=True)
    assert kept.tolist() == [True, True]  # due 11 and 11 ms: a tie is no overtaking
    kept, _ = schedule(_fates([5.0, 0.0], [False, True]), 10 * MS, P, reorder=True)
    assert kept.tolist() == [True, False]  # a lost sample overtakes nothing


def test_the_delay_is_never_negative() -> None:
    _kept, release = schedule(_fates([-50.0]), 10 * MS, P, reorder=False)
    assert release.tolist() == [0]


def test_kept_releases_never_decrease() -> None:
    fates = line_fates(replace(LOSSY, jitter_bound=0.03), 0, 20_000, P)
    for reorder in (False, True):
        kept, release = schedule(fates, 100 * MS, P, reorder=reorder)
        assert np.all(np.diff(release[kept]) >= 0)
        stamps = np.arange(20_000) * P
        assert np.all(release[kept] >= stamps[kept])


def _trace(tmp_path: Path, text: str) -> Path:
    path = tmp_path / 'trace.csv'
    path.write_text(text)
    return path


def test_a_trace_file_is_read_with_header_and_comments(tmp_path: Path) -> None:
    path = _trace(tmp_path, 'time_s, offset_s\n# ramp\n0, 0\n1.5 0.02  # blanks work too\n\n'
                            '3.0,-0.01\n')
    assert load_trace(path) == ((0.0, 1.5, 3.0), (0.0, 0.02, -0.01))


@pytest.mark.parametrize(('text', 'match'), [
    ('0, 0\nabc, 1\n', 'row 2: .* not two numbers'),
    ('0, 0, 0\n', 'row 1: expected 2 columns'),
    ('0, 0\n1, nan\n', 'row 2: values must be finite'),
    ('0, 0\n2, 0\n2, 0.1\n', 'row 3: time 2 s is not after'),
    ('-1, 0\n', 'row 1: time -1 s is negative'),
    ('0, 61\n', 'row 1: offset 61 s is out of range'),
    ('# nothing\n', 'has no rows'),
    ('time, offset\ntime, offset\n', 'row 2'),
])
def test_a_bad_trace_file_is_refused_naming_file_and_row(tmp_path: Path, text: str,
                                                         match: str) -> None:
    path = _trace(tmp_path, text)
    with pytest.raises(TraceError, match=match) as err:
        load_trace(path)
    assert str(path) in str(err.value)


def test_a_missing_trace_file_is_refused(tmp_path: Path) -> None:
    with pytest.raises(TraceError, match='cannot be read'):
        load_trace(tmp_path / 'none.csv')


def test_the_default_configuration_is_unimpaired(config: TeleopConfig) -> None:
    assert not config.impairment.active
    assert config.impairment.to_dict()['seed'] == 0


def test_the_configuration_reads_the_keys_and_the_trace(config: TeleopConfig,
                                                        tmp_path: Path) -> None:
    pre = 'channel.impairment.'
    c = config.with_overrides(**{pre + 'loss.good': 0.05, pre + 'jitter.bound': 0.01,
                                 pre + 'reorder': 1, pre + 'seed': 42})
    assert c.impairment == Impairment(seed=42, jitter_bound=0.01, loss_good=0.05, reorder=True)
    path = _trace(tmp_path, '0, 0\n10, 0.05\n')
    c = config.with_overrides(**{pre + 'profile.file': str(path)})
    assert c.impairment.profile_offsets == (0.0, 0.05)
    assert c.impairment.varying
    with pytest.raises(ConfigError, match='both give a delay profile'):
        config.with_overrides(**{pre + 'profile.file': str(path), pre + 'profile.times': [1.0]})


@pytest.mark.parametrize(('key', 'value', 'match'), [
    ('loss.good', 1.5, "'channel.impairment.loss.good' = 1.5 is out of range"),
    ('jitter.bound', -0.001, 'must be >= 0'),
    ('jitter.distribution', 'pareto', 'is not one of uniform, normal'),
    ('reorder', 2, 'must be <= 1'),
    ('profile.offsets', [0.0, 0.1], 'as many elements as'),
])
def test_bad_impairment_values_are_refused_naming_the_key(config: TeleopConfig, key: str,
                                                          value: object, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        config.with_overrides(**{'channel.impairment.' + key: value})  # type: ignore[arg-type]


def test_profile_times_must_increase(config: TeleopConfig) -> None:
    pre = 'channel.impairment.'
    with pytest.raises(ConfigError, match='element 1 = 1 s follows 2 s'):
        config.with_overrides(**{pre + 'profile.times': [2.0, 1.0],
                                 pre + 'profile.offsets': [0.0, 0.1]})


def test_staleness_is_the_oldest_the_newest_sample_gets() -> None:
    """Two deliveries 1 ms apart: age T; after a lost sample: T + P, counted above T + P / 2."""
    kept = np.array([True, True, False, True])
    release = np.array([10, 11, 12, 13]) * MS
    assert staleness(kept, release, P, 11 * MS) == (12 * MS, 1)
    assert staleness(kept, release, P, 12 * MS) == (12 * MS, 0)
    assert staleness(kept[:1], release[:1], P, 0) == (0, 0)
