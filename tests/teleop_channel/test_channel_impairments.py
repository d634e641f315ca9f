"""The channel over DDS applies the seeded impairments exactly as the offline run plans them."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from teleop_core.config import load_config
from teleop_core.sim import release_plan
from teleop_runtime.cdr import JointStateCodec, decode_joint_state
from tests.ros_harness import CONFIG, Proc, Received, node_argv, probe, processes

pytestmark = [pytest.mark.ros, pytest.mark.slow]

N = 1500
PERIOD_NS = 1_000_000
IMPAIRMENT = {'channel.impairment.seed': 11, 'channel.impairment.loss.good': 0.05,
              'channel.impairment.jitter.bound': 0.01}


def _received(rec: Received) -> tuple[np.ndarray, np.ndarray]:
    """Stamps in arrival order and their delays (arrival - stamp), ns."""
    stamps = np.array([decode_joint_state(d)[0] for d in list(rec.data)], dtype=np.int64)
    return stamps, np.array(rec.times[:stamps.size], dtype=np.int64) - stamps


def _as_receiver(stamps: np.ndarray) -> np.ndarray:
    """Mask of the samples a side applies: none older than the newest before it."""
    newest = np.maximum.accumulate(stamps)
    return np.concatenate([[True], stamps[1:] >= newest[:-1]])


@pytest.mark.parametrize(('reorder', 'domain'), [(0, 121), (1, 122)])
def test_the_channel_applies_the_fates_the_offline_run_plans(tmp_path: Path, reorder: int,
                                                             domain: int) -> None:
    """Same seed: the receiver takes exactly the samples the offline plan keeps, at its delays.

    A sample is stamped start + i P; the channel counts its index from the first sample it
    relays. With reordering, the overtaken samples do arrive and the receiver's rule drops them.
    """
    values = {**IMPAIRMENT, 'channel.impairment.reorder': reorder}
    config = load_config(CONFIG, overrides=values)
    # The publisher below may stall on a loaded host; a long timeout keeps every sample fresh.
    argv = node_argv('teleop_channel.channel_node', 'safety.remote_timeout:=0.5',
                     *(f'{k}:={v}' for k, v in values.items()))
    channel = Proc('channel', argv, tmp_path / 'ch.log')
    with probe(domain) as pr, processes([channel], domain, realtime=True):
        outs = [pr.subscribe('/slave/remote_state', JointState),
                pr.subscribe('/master/remote_state', JointState)]
        pubs = [pr.publisher('/master/joint_states', JointState),
                pr.publisher('/slave/joint_states', JointState)]
        pr.wait_for_publishers(['/slave/remote_state', '/master/remote_state'], 20.0, [channel])
        pr.wait_for_subscribers(pubs, 10.0, 'the channel subscribing', settle=1.0)
        codecs = [JointStateCodec([f'{s}_joint1', f'{s}_joint2']) for s in ('master', 'slave')]
        start = time.time_ns() + 100_000_000
        for i in range(N):
            stamp = start + i * PERIOD_NS
            time.sleep(max(0.0, (stamp - time.time_ns()) * 1e-9))
            for pub, codec in zip(pubs, codecs, strict=True):
                pub.publish(codec.encode(stamp, float(i), 0.0, 0.0, 0.0, 0.0, 0.0))
        plans = [release_plan(config, line, N) for line in (0, 1)]
        arriving = [int(np.sum(~np.isin(np.arange(N), _lost(config, line))))
                    for line in (0, 1)]
        pr.wait_for(lambda: all(len(o.data) >= n for o, n in zip(outs, arriving, strict=True)),
                    20.0, 'every sample the plan does not lose')
        time.sleep(0.3)
        assert channel.stop() == 0, channel.output()[-2000:]
    for line, (out, (plan, _)) in enumerate(zip(outs, plans, strict=True)):
        stamps, delays = _received(out)
        kept = _as_receiver(stamps)
        index = (stamps - start) // PERIOD_NS
        planned = np.flatnonzero(plan >= 0)
        assert index[kept].tolist() == planned.tolist(), f'line {line}'
        assert len(stamps) == arriving[line]  # nothing else arrived, nothing twice
        want = plan[planned] - planned * PERIOD_NS
        err = delays[kept] - want
        assert np.median(np.abs(err)) < 2e6, f'line {line}: {np.median(np.abs(err))} ns'
        # The planned spread of the delays is there, not washed out.
        def spread(x: np.ndarray) -> float:
            return float(np.percentile(x, 90) - np.percentile(x, 10))
        assert spread(delays[kept]) > 0.8 * spread(want) > 3e6


def _lost(config: object, line: int) -> np.ndarray:
    """Indices of the samples the seeded fates lose on ``line`` (before any reordering)."""
    from teleop_core.impairments import line_fates

    imp = config.impairment  # type: ignore[attr-defined]
    return np.flatnonzero(line_fates(imp, line, N, PERIOD_NS).lost)
