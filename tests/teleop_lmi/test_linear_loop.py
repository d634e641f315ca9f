"""The nominal linear loop: equilibrium, A0/A1/A2, round-trip structure."""

from __future__ import annotations

import numpy as np
import pytest

from teleop_core.arm import FoldedArm
from teleop_core.config import TeleopConfig
from teleop_core.sim import simulate
from teleop_lmi.linear_loop import finite_difference_matrices, linear_loop, solve_equilibrium
from teleop_lmi.sim_check import equilibrium_config
from teleop_lmi.spectrum import rightmost_roots


def test_equilibrium_solves_the_static_equations(preset_config: TeleopConfig) -> None:
    """At q* the coupled static torques balance on both sides (accelerations vanish)."""
    qm, qs = solve_equilibrium(preset_config)
    kl = preset_config.controller.k * preset_config.controller.sliding_lambda
    zero = np.zeros(2)
    acc_m = FoldedArm(preset_config.master).acceleration(qm, zero, kl * (qs - qm), 0.0)
    acc_s = FoldedArm(preset_config.slave).acceleration(qs, zero, kl * (qm - qs), 0.0)
    assert np.max(np.abs(acc_m)) < 1e-8
    assert np.max(np.abs(acc_s)) < 1e-8


def test_equilibrium_has_a_static_offset(baseline: TeleopConfig) -> None:
    """Different friction on the two sides: the arms do not sit at the same q (e* != 0).

    The standing coupling torques are equal and opposite, and each alone holds its arm at q*.
    """
    loop = linear_loop(baseline)
    assert np.max(np.abs(loop.static_error)) > 1e-5
    np.testing.assert_allclose(loop.master.static_torque, -loop.slave.static_torque)
    zero = np.zeros(2)
    for side, lin in ((baseline.master, loop.master), (baseline.slave, loop.slave)):
        acc = FoldedArm(side).acceleration(lin.q_star, zero, lin.static_torque, 0.0)
        assert np.max(np.abs(acc)) < 1e-8
        assert np.max(np.abs(lin.static_torque)) > 1e-4  # it holds a real load


def test_matrices_match_finite_differences(preset_config: TeleopConfig) -> None:
    """A0, A1, A2 agree with central differences of arm.acceleration to 1e-6 relative."""
    loop = linear_loop(preset_config)
    for analytic, numeric in zip((loop.a0, loop.a1, loop.a2),
                                 finite_difference_matrices(preset_config, loop), strict=True):
        scale = np.max(np.abs(analytic))
        assert np.max(np.abs(analytic - numeric)) <= 1e-6 * scale


def test_coupling_structure(baseline: TeleopConfig) -> None:
    """A1 only feeds the master's state into the slave rows, A2 the slave's into the master."""
    loop = linear_loop(baseline)
    assert not np.any(loop.a1[:4, :])
    assert not np.any(loop.a1[:, 4:])
    assert not np.any(loop.a2[4:, :])
    assert not np.any(loop.a2[:, :4])


@pytest.mark.parametrize(('tm', 'ts'), [(0.0, 0.2), (0.05, 0.15), (0.17, 0.03)])
def test_spectrum_depends_on_round_trip_only(baseline: TeleopConfig, tm: float,
                                            ts: float) -> None:
    """Any split of T_m + T_s = 0.2 s has the rightmost roots of the symmetric split."""
    loop = linear_loop(baseline)
    ref = rightmost_roots(loop.a0, [(loop.a1, 0.1), (loop.a2, 0.1)]).roots[:3]
    got = rightmost_roots(loop.a0, [(loop.a1, tm), (loop.a2, ts)]).roots[:3]
    np.testing.assert_allclose(got, ref, rtol=1e-8)
    a, b = loop.round_trip()
    single = rightmost_roots(a, [(b, tm + ts)]).roots[:3]
    np.testing.assert_allclose(single, ref, rtol=1e-8)


@pytest.mark.slow
def test_equilibrium_matches_a_long_simulation(baseline: TeleopConfig) -> None:
    """Started next to q* without operator force, the simulator settles within 1e-3 rad of it.

    The residual offset comes from the adaptive terms (d_hat keeps a small robust torque while
    r* = Lambda e* != 0), which the nominal equilibrium leaves out.
    """
    cfg = equilibrium_config(baseline, duration=30.0)
    q0 = cfg.master.q0
    from dataclasses import replace

    start = replace(cfg, master=replace(cfg.master, q0=(q0[0] + 0.02, q0[1] - 0.02)))
    res = simulate(start)
    q_end = np.concatenate([res.master.q[-1], res.slave.q[-1]])
    q_star = np.concatenate([cfg.master.q0, cfg.slave.q0])
    assert np.max(np.abs(q_end - q_star)) < 1e-3
