"""The one place that decides how the numerical kernels are compiled.

The inner loop (arm RK4 step plus controller, about 10^5 steps per side for the 25 s scenario)
is compiled with numba; see the README section "Why numba" for the reasons and the measured figures.
``cache=True`` stores the machine code next to the sources, so only the first run on a machine pays
the compile time. Setting ``TELEOP_NO_JIT=1`` runs the same kernels as plain Python (slow, but handy
under a debugger or a coverage tool).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar, cast

F = TypeVar('F', bound=Callable[..., Any])

_DISABLED = os.environ.get('TELEOP_NO_JIT', '') not in ('', '0')

if _DISABLED:
    def njit(fn: F) -> F:
        """Return ``fn`` unchanged (JIT disabled through TELEOP_NO_JIT)."""
        return fn
else:
    import numba

    def njit(fn: F) -> F:
        """Compile ``fn`` in nopython mode with an on-disk cache, keeping its type for mypy."""
        return cast(F, numba.njit(cache=True, nogil=True)(fn))
