"""The QoS profile of the qos.* parameters (no DDS)."""

from __future__ import annotations

import pytest
from rclpy.qos import HistoryPolicy, ReliabilityPolicy

from teleop_runtime.node_schema import RELIABILITIES, QosParams
from teleop_runtime.qos import make_qos, newest_only


@pytest.mark.parametrize(('choice', 'policy'), [('reliable', ReliabilityPolicy.RELIABLE),
                                                ('best_effort', ReliabilityPolicy.BEST_EFFORT)])
def test_every_reliability_choice_gives_its_policy(choice: str, policy: object) -> None:
    profile = make_qos(QosParams(reliability=choice, depth=7))
    assert profile.reliability == policy
    assert profile.history == HistoryPolicy.KEEP_LAST
    assert profile.depth == 7


def test_every_declared_choice_has_a_policy() -> None:
    for choice in RELIABILITIES:
        make_qos(QosParams(reliability=choice, depth=1))


@pytest.mark.parametrize('choice', RELIABILITIES)
def test_newest_only_keeps_one_sample_and_the_reliability(choice: str) -> None:
    base = make_qos(QosParams(reliability=choice, depth=1000))
    profile = newest_only(base)
    assert profile.depth == 1
    assert profile.history == HistoryPolicy.KEEP_LAST
    assert profile.reliability == base.reliability
    assert base.depth == 1000  # the node's own profile is left as it was
