r"""The exact spectrum of a linear delay system, independent of any LMI (stability.md, section 4).

For :math:`\dot x = A_0 x + \sum_k A_k x(t - \tau_k)` the characteristic matrix is
:math:`\Delta(s) = sI - A_0 - \sum_k A_k e^{-s\tau_k}`. The rightmost roots of
:math:`\det\Delta(s) = 0` come from a Chebyshev collocation of the infinitesimal generator on
:math:`[-\tau_{max}, 0]` (Breda, Maset and Vermiglio, 2005), each polished by Newton's method on
:math:`\det\Delta` (step :math:`1/\mathrm{tr}(\Delta^{-1}\Delta')`), and the collocation size
is doubled until the rightmost root no longer moves. The decay rate is minus the spectral abscissa.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from teleop_lmi.errors import LmiInputError, SpectrumError

__all__ = [
    'LoopGain',
    'Spectrum',
    'chebyshev',
    'loop_gain',
    'newton_root',
    'rightmost_roots',
]


@dataclass(frozen=True)
class Spectrum:
    """Rightmost characteristic roots (upper half plane, sorted by real part, descending)."""

    roots: np.ndarray
    size: int
    """Collocation size M at which the rightmost root converged."""
    change: float
    """|s(M) - s(M/2)| of the rightmost root: the convergence check."""
    residual: float
    """Smallest singular value of Delta(s) at the rightmost root, relative to ||Delta(s)||."""

    @property
    def abscissa(self) -> float:
        """Spectral abscissa max Re s."""
        return float(self.roots[0].real)

    @property
    def decay_rate(self) -> float:
        """Minus the spectral abscissa, 1/s."""
        return -self.abscissa


def chebyshev(m: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev points cos(j pi / m), j = 0..m, and the differentiation matrix (Trefethen)."""
    if m < 1:
        msg = f'collocation size must be >= 1, got {m}'
        raise LmiInputError(msg)
    x = np.cos(np.pi * np.arange(m + 1) / m)
    c = np.ones(m + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** np.arange(m + 1)
    dx = x[:, None] - x[None, :]
    d = np.outer(c, 1.0 / c) / (dx + np.eye(m + 1))
    d -= np.diag(d.sum(axis=1))
    return x, d


def _interp_row(nodes: np.ndarray, point: float) -> np.ndarray:
    """Barycentric Lagrange weights of Chebyshev ``nodes`` at ``point``."""
    m = nodes.size - 1
    w = (-1.0) ** np.arange(m + 1)
    w[0] *= 0.5
    w[-1] *= 0.5
    diff = point - nodes
    hit = np.flatnonzero(np.abs(diff) < 1e-14)
    if hit.size:
        row = np.zeros(m + 1)
        row[hit[0]] = 1.0
        return row
    terms = w / diff
    return np.asarray(terms / terms.sum(), dtype=float)


def _check(a0: np.ndarray, delayed: Sequence[tuple[np.ndarray, float]]) -> int:
    n = a0.shape[0]
    if a0.ndim != 2 or a0.shape != (n, n):
        msg = f'A0 must be square, got shape {a0.shape}'
        raise LmiInputError(msg)
    for a, tau in delayed:
        if a.shape != (n, n):
            msg = f'delayed matrices must have shape ({n}, {n}), got {a.shape}'
            raise LmiInputError(msg)
        if not (math.isfinite(tau) and tau >= 0.0):
            msg = f'delays must be finite and >= 0, got {tau!r}'
            raise LmiInputError(msg)
    return int(n)


def generator_matrix(a0: np.ndarray, delayed: Sequence[tuple[np.ndarray, float]], m: int
                     ) -> np.ndarray:
    """Collocation of the infinitesimal generator on m + 1 Chebyshev nodes of [-tau_max, 0]."""
    n = _check(a0, delayed)
    tau_max = max(t for _, t in delayed)
    x, d = chebyshev(m)
    theta = 0.5 * tau_max * (x - 1.0)
    big = np.zeros((n * (m + 1), n * (m + 1)))
    big[n:, :] = np.kron(d[1:, :] * (2.0 / tau_max), np.eye(n))
    big[:n, :n] = a0
    for a, tau in delayed:
        big[:n, :] += np.kron(_interp_row(theta, -tau)[None, :], a)
    return big


def _char(a0: np.ndarray, delayed: Sequence[tuple[np.ndarray, float]], s: complex
          ) -> tuple[np.ndarray, np.ndarray]:
    n = a0.shape[0]
    delta = s * np.eye(n, dtype=complex) - a0
    ddelta = np.eye(n, dtype=complex)
    for a, tau in delayed:
        ex = np.exp(-s * tau)
        delta -= a * ex
        ddelta += a * (tau * ex)
    return delta, ddelta


def newton_root(a0: np.ndarray, delayed: Sequence[tuple[np.ndarray, float]], s0: complex, *,
                tol: float = 1e-12, max_iter: int = 50) -> tuple[complex, bool]:
    """Polish a root of det(Delta(s)) by Newton's method; return (root, converged)."""
    s = complex(s0)
    for _ in range(max_iter):
        delta, ddelta = _char(a0, delayed, s)
        try:
            tr = complex(np.trace(np.linalg.solve(delta, ddelta)))
        except np.linalg.LinAlgError:
            return s, True  # Delta exactly singular: s is a root
        if tr == 0:
            return s, False
        step = 1.0 / tr
        s -= step
        if abs(step) <= tol * max(1.0, abs(s)):
            return s, True
    return s, False


def _relative_smin(a0: np.ndarray, delayed: Sequence[tuple[np.ndarray, float]], s: complex
                   ) -> float:
    sv = np.linalg.svd(_char(a0, delayed, s)[0], compute_uv=False)
    return float(sv[-1] / sv[0]) if sv[0] > 0.0 else 0.0


def rightmost_roots(a0: np.ndarray, delayed: Sequence[tuple[np.ndarray, float]], *,
                    count: int = 6, m0: int = 16, m_max: int = 256, tol: float = 1e-9
                    ) -> Spectrum:
    """Rightmost roots of x' = A0 x + sum_k A_k x(t - tau_k).

    :param delayed: pairs (A_k, tau_k); all tau_k = 0 reduces to eig(A0 + sum A_k).
    :param count: number of roots (upper half plane) to return.
    :param m0: first collocation size; it is doubled until the rightmost root moves less than
        ``tol`` (relative) between M/2 and M.
    :raises LmiInputError: bad shapes or delays.
    :raises SpectrumError: no convergence up to ``m_max``.
    """
    a0 = np.asarray(a0, dtype=float)
    delayed = [(np.asarray(a, dtype=float), float(t)) for a, t in delayed]
    _check(a0, delayed)
    if all(t == 0.0 for _, t in delayed):
        ev = np.linalg.eigvals(a0 + sum((a for a, _ in delayed), np.zeros_like(a0)))
        roots = _sorted_upper(ev)[:count]
        return Spectrum(roots=roots, size=0, change=0.0, residual=0.0)
    prev: complex | None = None
    m = m0
    while m <= m_max:
        ev = np.linalg.eigvals(generator_matrix(a0, delayed, m))
        cand = _sorted_upper(ev)[:2 * count + 2]
        polished = []
        for s0 in cand:
            s, ok = newton_root(a0, delayed, complex(s0))
            if ok and abs(s - s0) < 1e-2 * max(1.0, abs(s0)):
                polished.append(s)
        roots = _dedupe(np.asarray(polished, dtype=complex))
        if roots.size and prev is not None:
            change = abs(roots[0] - prev)
            if change <= tol * max(1.0, abs(prev)):
                return Spectrum(roots=roots[:count], size=m, change=float(change),
                                residual=_relative_smin(a0, delayed, roots[0]))
        prev = complex(roots[0]) if roots.size else None
        m *= 2
    msg = f'rightmost root not converged up to collocation size {m_max}'
    raise SpectrumError(msg)


def _sorted_upper(ev: np.ndarray) -> np.ndarray:
    ev = ev[ev.imag >= -1e-9 * np.maximum(1.0, np.abs(ev))]
    return ev[np.argsort(-ev.real)]


def _dedupe(roots: np.ndarray) -> np.ndarray:
    roots = roots[np.argsort(-roots.real)]
    out: list[complex] = []
    for raw in roots:
        s = complex(raw)
        if abs(s.imag) < 1e-9 * max(1.0, abs(s)):
            s = complex(s.real, abs(s.imag))
        if s.imag < 0:
            continue
        if all(abs(s - t) > 1e-7 * max(1.0, abs(s)) for t in out):
            out.append(s)
    return np.asarray(out, dtype=complex)


@dataclass(frozen=True)
class LoopGain:
    """Frequency sweep of the round-trip loop gain rho(G_m(jw) G_s(jw)) (stability.md, 4.2)."""

    omega: np.ndarray
    rho: np.ndarray
    local_hurwitz: bool

    @property
    def peak(self) -> float:
        """sup_w rho(L(jw)) on the grid."""
        return float(self.rho.max())

    @property
    def delay_independent(self) -> bool:
        """Stable for every constant delay: local loops Hurwitz and the peak below 1."""
        return self.local_hurwitz and self.peak < 1.0


def loop_gain(local: tuple[np.ndarray, np.ndarray], remote: tuple[np.ndarray, np.ndarray],
              omega: np.ndarray | None = None) -> LoopGain:
    """Sweep rho((jw I - A_m)^-1 C_m (jw I - A_s)^-1 C_s) over ``omega``.

    :param local: (A_m, C_m): master local 4x4 block and its coupling from the slave.
    :param remote: (A_s, C_s): the same for the slave.
    """
    am, cm = local
    as_, cs = remote
    if omega is None:
        omega = np.concatenate([[0.0], np.logspace(-2, 4, 1500)])
    n = am.shape[0]
    jw = 1j * omega[:, None, None] * np.eye(n)[None, :, :]
    gm = np.linalg.solve(jw - am[None, :, :], np.broadcast_to(cm, (omega.size, n, n)))
    gs = np.linalg.solve(jw - as_[None, :, :], np.broadcast_to(cs, (omega.size, n, n)))
    rho = np.max(np.abs(np.linalg.eigvals(gm @ gs)), axis=1)
    hurwitz = bool(np.all(np.linalg.eigvals(am).real < 0)
                   and np.all(np.linalg.eigvals(as_).real < 0))
    return LoopGain(omega=omega, rho=rho, local_hurwitz=hurwitz)
