"""Which Fast DDS XML profile the nodes of a run get, checked before any node starts.

rmw_fastrtps reads the file named by ``FASTRTPS_DEFAULT_PROFILES_FILE`` (Fast DDS 2.x, ROS 2
Jazzy) when a process creates its first participant. A file it cannot parse is only logged, and
the node then runs with Fast DDS defaults; so the launchers check the file themselves first.
The project's profile (``config/fastdds.xml``) shortens the reliable writers' heartbeat period;
the README ("Timing") has the measurement behind it.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path

from teleop_runtime.errors import DdsProfileError

__all__ = ['DEFAULT_PROFILE_NAME', 'PROFILE_ENV', 'resolve_dds_profile']

PROFILE_ENV = 'FASTRTPS_DEFAULT_PROFILES_FILE'
DEFAULT_PROFILE_NAME = 'fastdds.xml'
_ROOTS = ('profiles', 'dds')  # Fast DDS accepts <profiles> or <dds><profiles>


def resolve_dds_profile(option: str | None, config_path: str | Path,
                        environ: Mapping[str, str]) -> tuple[Path | None, str]:
    """Return the profile file the nodes get (``None``: Fast DDS defaults) and why.

    :param option: ``--dds-profile`` as given: a file, ``'none'``, or ``None`` when not given.
        Not given: the caller's own ``FASTRTPS_DEFAULT_PROFILES_FILE`` if set, else
        ``fastdds.xml`` beside the parameter file if there is one, else none.
    :raises DdsProfileError: the chosen file is missing, unreadable or not a Fast DDS profile.
    """
    if option is not None and option.strip().lower() == 'none':
        return None, 'none (--dds-profile none): Fast DDS defaults'
    if option is not None:
        path, why = Path(option), '--dds-profile'
    elif environ.get(PROFILE_ENV):
        path, why = Path(environ[PROFILE_ENV]), f'from the environment ({PROFILE_ENV})'
    else:
        path = Path(config_path).resolve().parent / DEFAULT_PROFILE_NAME
        if not path.is_file():
            return None, (f'none ({DEFAULT_PROFILE_NAME} not found beside {config_path}): '
                          'Fast DDS defaults')
        why = f'beside {config_path}'
    path = path.resolve()
    _check(path)
    return path, why


def _check(path: Path) -> None:
    try:
        root = ET.parse(path).getroot()
    except FileNotFoundError:
        raise DdsProfileError(f'Fast DDS profile {path}: no such file (give an existing file '
                              "or 'none')") from None
    except OSError as exc:
        raise DdsProfileError(f'Fast DDS profile {path}: cannot be read: {exc.strerror}') from None
    except ET.ParseError as exc:
        raise DdsProfileError(f'Fast DDS profile {path}: not well-formed XML ({exc}); fix it '
                              "or give --dds-profile none") from None
    tag = root.tag.rsplit('}', 1)[-1]
    if tag not in _ROOTS:
        raise DdsProfileError(f'Fast DDS profile {path}: the root element is <{tag}>, expected '
                              '<profiles> or <dds> (a Fast DDS XML profile file)')
