"""The packages of this workspace, read from the source tree (the one list: ``src/*/package.xml``).

A package is a directory under ``src/`` with a ``package.xml``; nothing else names them. In a
source checkout (editable install, ``make``) the launcher puts each package's directory first on
the ``PYTHONPATH`` of the nodes it starts, so a node always runs the code of the checkout the
launcher came from. After ``colcon build`` there is no source tree and nothing is added.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ['package_dirs', 'source_root']


def source_root() -> Path | None:
    """The ``src/`` directory this package was loaded from, or None when installed."""
    src = Path(__file__).resolve().parents[2]
    return src if (src / 'teleop_bringup' / 'package.xml').is_file() else None


def package_dirs(src: Path | None = None) -> list[Path]:
    """Directories of the workspace's packages (sorted), empty when not in a source tree."""
    src = src if src is not None else source_root()
    if src is None:
        return []
    return sorted(p.parent for p in src.glob('*/package.xml'))
