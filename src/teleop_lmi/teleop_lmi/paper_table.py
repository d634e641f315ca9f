"""The paper's printed feasibility table (tab:LMI_feasibility), as data.

Apart from :mod:`teleop_lmi.paper_lmi` so that ``teleop-lmi --help`` can show its delays as the
default of ``sweep --delays`` without loading the solver stack.
"""

from __future__ import annotations

__all__ = ['PAPER_TABLE']

PAPER_TABLE: tuple[tuple[float, float, str], ...] = (
    (0.05, 442.1, 'Feasible'),
    (0.10, 330.6, 'Feasible'),
    (0.15, 209.2, 'Feasible'),
    (0.20, 107.1, 'Feasible'),
    (0.256, 0.0, 'Boundary of feasibility'),
    (0.30, -0.26, 'Infeasible'),
)
"""Rows (T, -lambda_max(Theta) as printed, status as printed); T = T_m = T_s in s."""
