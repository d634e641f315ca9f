"""The one place that decides how the numerical kernels are compiled.

The inner loop (arm RK4 step plus controller, about 10^5 steps per side for the 25 s scenario)
is compiled with numba; see docs/offline.md, "Why numba", for the reasons and the measured figures.
``cache=True`` stores the machine code on disk, so only the first run of a version pays the compile
time. numba checks a cached kernel only against its own source file, not against the kernels it
inlines from other modules (a loop in ``sim.py`` would keep an old ``controller.py`` after an
update), so the cache directory is keyed on the sources of the whole package
(:func:`kernel_cache_dir`): any change to them compiles everything afresh. ``NUMBA_CACHE_DIR``, when
set, is used as it is. Setting ``TELEOP_NO_JIT=1`` runs the same kernels as plain Python (slow,
but handy under a debugger or a coverage tool).
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

F = TypeVar('F', bound=Callable[..., Any])

PACKAGE_DIR = Path(__file__).resolve().parent


def kernel_cache_dir(package_dir: Path = PACKAGE_DIR, root: Path | None = None) -> Path:
    """The cache directory of this version of the kernels: ``<root>/teleop/numba/<hash>``.

    The hash covers the path and content of every ``.py`` file of the package; ``root`` defaults
    to ``$XDG_CACHE_HOME`` or ``~/.cache``.
    """
    digest = hashlib.sha256()
    for path in sorted(package_dir.rglob('*.py')):
        digest.update(path.relative_to(package_dir).as_posix().encode())
        digest.update(path.read_bytes())
    base = root or Path(os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache')
    return base / 'teleop' / 'numba' / digest.hexdigest()[:16]


_DISABLED = os.environ.get('TELEOP_NO_JIT', '') not in ('', '0')

if _DISABLED:
    def njit(fn: F) -> F:
        """Return ``fn`` unchanged (JIT disabled through TELEOP_NO_JIT)."""
        return fn
else:
    import numba

    if not os.environ.get('NUMBA_CACHE_DIR'):
        _dir = kernel_cache_dir()
        try:
            _dir.mkdir(parents=True, exist_ok=True)
            numba.config.CACHE_DIR = str(_dir)  # type: ignore[attr-defined]
        except OSError:
            pass  # not writable: numba's own locations (beside the sources) are used

    def njit(fn: F) -> F:
        """Compile ``fn`` in nopython mode with an on-disk cache, keeping its type for mypy."""
        return cast(F, numba.njit(cache=True, nogil=True)(fn))
