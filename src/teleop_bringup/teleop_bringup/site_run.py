"""A run over two sites: each ``teleop-launch --site`` supervises its own nodes, and they meet.

The coordinator waits for the other launcher's hello (its nodes answer), then for every node of
both sites on the graph and every recorded topic connected to its recorder, measures the clock
offset of the other site (refusing one above the bound), and publishes the common start time;
the other launcher sets it on its own nodes and confirms. Each runs to the end by its own clock
and stops its nodes; the other site then hands its node statistics to the coordinator, whose
report holds both. The topics are :mod:`teleop_bringup.site_link`'s.
"""

from __future__ import annotations

import socket
import sys
import time
import uuid
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

from teleop_bringup.clock_offset import (
    ClockOffsetError,
    ClockProbe,
    OffsetEstimate,
    check_offset,
    estimate_offset,
)
from teleop_bringup.processes import NodeProcess
from teleop_bringup.site_link import (
    HELLO_TOPIC,
    PING_TOPIC,
    PONG_TOPIC,
    START_TOPIC,
    STATS_TOPIC,
    SiteLink,
    bounded,
)
from teleop_bringup.sites import SiteRun, other_site
from teleop_bringup.supervise import (
    RunOutcome,
    set_start_time,
    supervise,
    wait_for_graph,
    wait_for_nodes,
    wait_until_spinning,
)
from teleop_core.stalls import StallMonitor
from teleop_runtime.errors import LaunchError

__all__ = ['CLOCK_PROBES', 'SiteTiming', 'supervise_site']

CLOCK_PROBES = 10
"""Round trips per measurement; the shortest one is used."""
_PROBE_TIMEOUT = 2.0  # s one probe may take before it counts as lost
_CONFIRM_TIMEOUT = 10.0  # s the other site may take to confirm the start
_HANDOVER_TIMEOUT = 10.0  # s a launcher waits for the other to acknowledge what it must take
_STATS_TIMEOUT = 60.0  # s the coordinator waits for the other site's statistics after its stop
SITE_LEAD = 1.0
"""s added to the lead of a two-site start: the start time still has to cross the network."""


@dataclass(frozen=True)
class SiteTiming:
    """The waits and bounds of a two-site run."""

    startup_timeout: float
    site_timeout: float
    """s a launcher waits for the other one (the hello, or the start)."""
    lead: float
    duration: float
    clock_bound_ms: float
    allow_clock_offset: bool


def supervise_site(procs: Sequence[NodeProcess], timed: Collection[str], site: SiteRun,
                   others: Collection[str], domain_id: int, timing: SiteTiming,
                   stats: Any, monitor: StallMonitor | None = None) -> RunOutcome:
    """Supervise this site's ``procs`` through a two-site run (:mod:`teleop_bringup.supervise`).

    :param others: the other site's node names (the coordinator waits for them).
    :param stats: ``() -> dict`` of this site's node statistics, called after the stop.
    """
    link = SiteLink(domain_id, site.coordinator)
    try:
        meet: _Coordinator | _Follower
        if site.coordinator:
            meet = _Coordinator(link, procs, timed, site, others, timing)
        else:
            meet = _Follower(link, procs, timed, site, timing)
        outcome = supervise(procs, timed, domain_id=domain_id,
                            startup_timeout=timing.startup_timeout, lead=timing.lead,
                            duration=timing.duration, monitor=monitor, begin=meet.begin)
        meet.finish(outcome, stats)
        return outcome
    finally:
        link.close()


class _Coordinator:
    """The coordinating site's side of the meeting."""

    def __init__(self, link: SiteLink, procs: Sequence[NodeProcess], timed: Collection[str],
                 site: SiteRun, others: Collection[str], timing: SiteTiming):
        self.link, self.procs, self.timed, self.site = link, procs, timed, site
        self.others, self.timing = others, timing
        self.run_id = uuid.uuid4().hex
        self.clock: OffsetEstimate | None = None
        self.pongs: dict[int, ClockProbe] = {}
        link.on(PONG_TOPIC, self._pong)

    def begin(self) -> int:
        """Meet the other site, measure its clock, start both; the start time."""
        try:
            return self._begin()
        except LaunchError as exc:
            self.link.send(START_TOPIC, {'run': self.run_id, 'abort': str(exc)})
            self.link.handed_over(START_TOPIC, 2.0)
            raise

    def _begin(self) -> int:
        t, link = self.timing, self.link
        deadline = time.monotonic() + t.startup_timeout
        clients = wait_until_spinning(link.node, link.executor, [p.name for p in self.procs],
                                      deadline)
        self._wait_hello()
        deadline = time.monotonic() + t.startup_timeout
        wait_for_nodes(link.node, self.procs, deadline, t.startup_timeout, self.others)
        wait_for_graph(link.node, self.procs, deadline)
        self.clock = self._measure_clock()
        start_ns = time.time_ns() + round((t.lead + SITE_LEAD) * 1e9)
        link.send(START_TOPIC, {'run': self.run_id, 'start_time_ns': start_ns,
                                'site': self.site.site, 'clock': self.clock.to_dict()})
        set_start_time(link.executor, {n: c for n, c in clients.items() if n in self.timed},
                       start_ns)
        started = link.spin_until(lambda: self._hello_state() in ('started', 'failed'),
                                  _CONFIRM_TIMEOUT, self.procs)
        hello = link.latest.get(HELLO_TOPIC, {})
        if not started or hello.get('state') != 'started':
            raise LaunchError(f"the {other_site(self.site.site)} site did not start: "
                              f"{hello.get('reason', 'no confirmation')}")
        return start_ns

    def _hello_state(self) -> str | None:
        state = self.link.latest.get(HELLO_TOPIC, {}).get('state')
        return str(state) if state is not None else None

    def _wait_hello(self) -> None:
        """Wait for the other launcher, and check that it runs the other half of this run."""
        other = other_site(self.site.site)
        print(f'waiting for the {other} site (teleop-launch --site {other}) ...', flush=True)
        if not self.link.spin_until(lambda: self._hello_state() is not None,
                                    self.timing.site_timeout, self.procs):
            raise LaunchError(f'the {other} site did not answer within '
                              f'{self.timing.site_timeout:g} s: start teleop-launch --site '
                              f'{other} there, with the same --domain-id and discovery')
        hello = self.link.latest[HELLO_TOPIC]
        if hello.get('site') != other or hello.get('channel_at') != self.site.channel_at:
            raise LaunchError(f"the other launcher runs site {hello.get('site')!r} with the "
                              f"channel at {hello.get('channel_at')!r}; this one needs site "
                              f'{other!r} with the channel at {self.site.channel_at!r}')
        print(f"the {other} site answered from {hello.get('host', '?')}", flush=True)

    def _pong(self, data: dict[str, Any], now: int) -> None:
        try:
            self.pongs[int(data['seq'])] = ClockProbe(int(data['t0']), int(data['t1']),
                                                      int(data['t2']), now)
        except (KeyError, TypeError, ValueError):
            return  # a malformed answer is a lost probe

    def _answered(self, seq: int) -> bool:
        return seq in self.pongs

    def _measure_clock(self) -> OffsetEstimate:
        """:data:`CLOCK_PROBES` round trips, one at a time; refuse an offset above the bound.

        The probes are volatile: sent only once both probe topics are matched, and a lost one
        is sent again (up to twice as many in all).
        """
        link = self.link
        link.spin_until(lambda: link.matched(PING_TOPIC) and link.matched(PONG_TOPIC),
                        self.timing.startup_timeout, self.procs)
        for seq in range(2 * CLOCK_PROBES):
            if len(self.pongs) >= CLOCK_PROBES:
                break
            link.send(PING_TOPIC, {'run': self.run_id, 'seq': seq, 't0': time.time_ns()})
            link.spin_until(partial(self._answered, seq), _PROBE_TIMEOUT, self.procs)
        try:
            est = estimate_offset(list(self.pongs.values()))
            print(check_offset(est, self.timing.clock_bound_ms, self.timing.allow_clock_offset),
                  flush=True)
        except ClockOffsetError as exc:
            raise LaunchError(str(exc)) from exc
        return est

    def finish(self, outcome: RunOutcome, stats: Any) -> None:
        """After the stop: take the other site's statistics into ``outcome.sites``."""
        outcome.sites['coordinator'] = self.site.site
        if self.clock is not None:
            outcome.sites['clock'] = {**self.clock.to_dict(),
                                      'bound_ms': self.timing.clock_bound_ms,
                                      'allowed': self.timing.allow_clock_offset}
        if outcome.start_ns == 0 or outcome.interrupted:
            return
        other = other_site(self.site.site)
        print(f'waiting for the node statistics of the {other} site ...', flush=True)
        got = self.link.spin_until(
            lambda: self.link.latest.get(STATS_TOPIC, {}).get('run') == self.run_id,
            _STATS_TIMEOUT)
        if not got:
            print(f'teleop-launch: no node statistics from the {other} site within '
                  f'{_STATS_TIMEOUT:g} s', file=sys.stderr)
            outcome.sites[other] = {'error': 'no statistics received'}
            return
        outcome.sites[other] = self.link.latest[STATS_TOPIC]


class _Follower:
    """The other site's side: answer, take the start time, hand the statistics over."""

    def __init__(self, link: SiteLink, procs: Sequence[NodeProcess], timed: Collection[str],
                 site: SiteRun, timing: SiteTiming):
        self.link, self.procs, self.timed, self.site, self.timing = link, procs, timed, site, timing
        self.run_id: str | None = None
        self.hello = {'site': site.site, 'channel_at': site.channel_at,
                      'host': socket.gethostname(), 'nodes': [p.name for p in procs]}
        link.on(PING_TOPIC, self._ping)

    def _ping(self, data: dict[str, Any], now: int) -> None:
        if 'seq' in data and 't0' in data:
            self.link.send(PONG_TOPIC, {'seq': data['seq'], 't0': data['t0'], 't1': now,
                                        't2': time.time_ns()})

    def begin(self) -> int:
        """Ready the own nodes, wait for the start time, set it; the start time."""
        try:
            return self._begin()
        except LaunchError as exc:
            self.link.send(HELLO_TOPIC, {**self.hello, 'state': 'failed', 'reason': str(exc)})
            self.link.handed_over(HELLO_TOPIC, 2.0)
            raise

    def _begin(self) -> int:
        t, link = self.timing, self.link
        deadline = time.monotonic() + t.startup_timeout
        wait_for_nodes(link.node, self.procs, deadline, t.startup_timeout)
        clients = wait_until_spinning(link.node, link.executor, [p.name for p in self.procs],
                                      deadline)
        link.send(HELLO_TOPIC, {**self.hello, 'state': 'ready'})
        other = other_site(self.site.site)
        print(f'waiting for the coordinator (teleop-launch --site {other} --coordinator) ...',
              flush=True)
        if not link.spin_until(lambda: START_TOPIC in link.latest, t.site_timeout, self.procs):
            raise LaunchError(f'no start from the coordinator within {t.site_timeout:g} s: start '
                              f'teleop-launch --site {other} --coordinator there, with the same '
                              '--domain-id and discovery')
        start = link.latest[START_TOPIC]
        if 'abort' in start:
            raise LaunchError(f"the coordinator did not start: {start['abort']}")
        start_ns = int(start['start_time_ns'])
        if start_ns <= time.time_ns():
            raise LaunchError(f'the start time from the coordinator is '
                              f'{(time.time_ns() - start_ns) / 1e6:.0f} ms in the past (clocks '
                              'apart, or a stale start)')
        self.run_id = str(start['run'])
        clock = start.get('clock', {})
        print(f"this site's clock is {clock.get('offset_ms', float('nan')):+.3f} ms ahead of the "
              "coordinator's (measured there)", flush=True)
        set_start_time(link.executor, {n: c for n, c in clients.items() if n in self.timed},
                       start_ns)
        link.send(HELLO_TOPIC, {**self.hello, 'state': 'started'})
        return start_ns

    def finish(self, outcome: RunOutcome, stats: Any) -> None:
        """After the stop: hand this site's statistics to the coordinator."""
        if self.run_id is None or outcome.interrupted:
            return
        outcome_text = ('died: ' + outcome.died.name) if outcome.died is not None else 'done'
        self.link.send(STATS_TOPIC, bounded({'run': self.run_id, 'site': self.site.site,
                                             'host': self.hello['host'],
                                             'outcome': outcome_text, 'nodes': stats()}))
        if not self.link.handed_over(STATS_TOPIC, _HANDOVER_TIMEOUT):
            print('teleop-launch: the coordinator did not take the node statistics',
                  file=sys.stderr)
