"""Metrics of the paper's gain table (tab:gainresults), from sampled signals.

Definitions (docs/paper.md, scenario values): e1 = q_m1 - q_s1 at the same instant;
mean |e1| over the run; settling = the time after which |e1| stays below 0.05 rad; RMS and peak of
the master joint-1 torque after saturation. The signals are the published samples (the same ones
a bag holds), so the offline run and a recorded run are measured alike.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from teleop_core.errors import SampleError

__all__ = ['SETTLING_THRESHOLD', 'GainMetrics', 'GainMetricsAccumulator', 'gain_metrics']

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


class GainMetricsAccumulator:
    """The gain-table metrics over samples fed in time order, chunk by chunk.

    Memory stays constant however long the run: running sums for the means and the RMS, running
    peaks, and for the settling time only the last excursion above the threshold and the largest
    error since. :func:`gain_metrics` is this class fed in one chunk.
    """

    def __init__(self, threshold: float = SETTLING_THRESHOLD):
        self.threshold = threshold
        self.n = 0
        self._sum_e = np.zeros(2)
        self._sum_tau2 = 0.0
        self._peak_tau = 0.0
        self._t_last = -np.inf
        # Time of the first sample after the last excursion (the first sample if none yet).
        self._settle: float | None = None
        self._settle_pending = False          # the last excursion was the last sample so far
        self._max_after = np.zeros(2)

    def update(self, t: object, q_master: object, q_slave: object, tau_master: object) -> None:
        """Feed samples at common times ``t`` (increasing, after every earlier chunk).

        :raises SampleError: shapes disagree, values are not finite, or time goes back.
        """
        tt = np.asarray(t, dtype=float).reshape(-1)
        qm, qs, tm = (np.asarray(x, dtype=float) for x in (q_master, q_slave, tau_master))
        n = tt.shape[0]
        for name, arr in (('q_master', qm), ('q_slave', qs), ('tau_master', tm)):
            if arr.shape != (n, 2):
                raise SampleError(f'{name} must have shape ({n}, 2) to match t, got {arr.shape}')
        if n == 0:
            return
        if not all(np.all(np.isfinite(a)) for a in (tt, qm, qs, tm)):
            raise SampleError('metrics inputs must be finite')
        if tt[0] <= self._t_last or np.any(np.diff(tt) <= 0):
            raise SampleError('sample times must be strictly increasing across updates')
        if self.n == 0:
            self._settle = float(tt[0])
        e = np.abs(qm - qs)
        self.n += n
        self._sum_e += e.sum(axis=0)
        self._sum_tau2 += float(np.sum(tm[:, 0] ** 2))
        self._peak_tau = max(self._peak_tau, float(np.max(np.abs(tm[:, 0]))))
        if self._settle_pending:
            self._settle, self._settle_pending = float(tt[0]), False
        above = np.flatnonzero(e[:, 0] >= self.threshold)
        if above.size:
            last = int(above[-1])
            if last == n - 1:
                self._settle_pending = True
                self._max_after[:] = 0.0
            else:
                self._settle = float(tt[last + 1])
                self._max_after = e[last + 1:].max(axis=0)
        else:
            self._max_after = np.maximum(self._max_after, e.max(axis=0))
        self._t_last = float(tt[-1])

    def result(self) -> GainMetrics:
        """The metrics of everything fed so far.

        :raises SampleError: fewer than 2 samples.
        """
        if self.n < 2:
            raise SampleError(f'need at least 2 samples to compute metrics, got {self.n}')
        settle = None if self._settle_pending else self._settle
        return GainMetrics(
            mean_abs_e1=float(self._sum_e[0] / self.n),
            mean_abs_e2=float(self._sum_e[1] / self.n),
            max_abs_e1_after_settling=None if settle is None else float(self._max_after[0]),
            max_abs_e2_after_settling=None if settle is None else float(self._max_after[1]),
            settling_time=settle,
            rms_tau_m1=float(np.sqrt(self._sum_tau2 / self.n)),
            peak_tau_m1=self._peak_tau,
            samples=self.n,
        )


def gain_metrics(t: object, q_master: object, q_slave: object, tau_master: object,
                 threshold: float = SETTLING_THRESHOLD) -> GainMetrics:
    """Compute the metrics from samples at common times ``t``.

    :param t: sample times, (N,), increasing.
    :param q_master: master joint positions, (N, 2).
    :param q_slave: slave joint positions at the same instants, (N, 2).
    :param tau_master: master applied torques, (N, 2).
    :raises SampleError: shapes disagree, fewer than 2 samples, or non-finite values.
    """
    acc = GainMetricsAccumulator(threshold)
    acc.update(t, q_master, q_slave, tau_master)
    return acc.result()
