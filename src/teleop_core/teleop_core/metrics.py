"""Metrics of the paper's gain table (tab:gainresults), from sampled signals.

Definitions (PAPER_NOTES, "Metrics of the gain table"): e1 = q_m1 - q_s1 at the same instant;
mean |e1| over the run; settling = the time after which |e1| stays below 0.05 rad; RMS and peak of
the master joint-1 torque after saturation. The signals are the published samples (the same ones
a bag holds), so the offline run and a recorded run are measured alike.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from teleop_core.errors import SampleError

__all__ = ['SETTLING_THRESHOLD', 'GainMetrics', 'gain_metrics', 'settling_time']

SETTLING_THRESHOLD = 0.05
"""rad; |e1| must stay below this for the run to count as settled."""


@dataclass(frozen=True)
class GainMetrics:
    """Gain-table metrics of one run; ``to_dict`` gives the stable JSON keys."""

    mean_abs_e1: float
    mean_abs_e2: float
    max_abs_e1_after_settling: float | None
    max_abs_e2_after_settling: float | None
    settling_time: float | None
    rms_tau_m1: float
    peak_tau_m1: float
    samples: int

    def to_dict(self) -> dict[str, float | int | None]:
        """Plain dict with the documented key names (units in the README)."""
        return asdict(self)


def settling_time(t: np.ndarray, err: np.ndarray,
                  threshold: float = SETTLING_THRESHOLD) -> float | None:
    """First time after which ``|err|`` stays below ``threshold``.

    None if the last sample is not below it (the run never settles); ``t[0]`` if it never leaves
    the band.
    """
    above = np.flatnonzero(np.abs(err) >= threshold)
    if above.size == 0:
        return float(t[0])
    last = int(above[-1])
    if last == t.size - 1:
        return None
    return float(t[last + 1])


def gain_metrics(t: object, q_master: object, q_slave: object, tau_master: object,
                 threshold: float = SETTLING_THRESHOLD) -> GainMetrics:
    """Compute the metrics from samples at common times ``t``.

    :param t: sample times, (N,), increasing.
    :param q_master: master joint positions, (N, 2).
    :param q_slave: slave joint positions at the same instants, (N, 2).
    :param tau_master: master applied torques, (N, 2).
    :raises SampleError: shapes disagree, fewer than 2 samples, or non-finite values.
    """
    tt = np.asarray(t, dtype=float)
    qm, qs, tm = (np.asarray(x, dtype=float) for x in (q_master, q_slave, tau_master))
    n = tt.shape[0] if tt.ndim == 1 else -1
    for name, arr in (('q_master', qm), ('q_slave', qs), ('tau_master', tm)):
        if arr.shape != (n, 2):
            raise SampleError(f'{name} must have shape ({n}, 2) to match t, got {arr.shape}')
    if n < 2:
        raise SampleError(f'need at least 2 samples to compute metrics, got {n}')
    if not all(np.all(np.isfinite(a)) for a in (tt, qm, qs, tm)):
        raise SampleError('metrics inputs must be finite')
    e = qm - qs
    ts = settling_time(tt, e[:, 0], threshold)
    after = None if ts is None else tt >= ts
    return GainMetrics(
        mean_abs_e1=float(np.mean(np.abs(e[:, 0]))),
        mean_abs_e2=float(np.mean(np.abs(e[:, 1]))),
        max_abs_e1_after_settling=None if after is None else float(np.max(np.abs(e[after, 0]))),
        max_abs_e2_after_settling=None if after is None else float(np.max(np.abs(e[after, 1]))),
        settling_time=ts,
        rms_tau_m1=float(np.sqrt(np.mean(tm[:, 0] ** 2))),
        peak_tau_m1=float(np.max(np.abs(tm[:, 0]))),
        samples=n,
    )
