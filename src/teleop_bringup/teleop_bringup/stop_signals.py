"""SIGINT, SIGTERM and SIGHUP to ``teleop-launch``: one orderly stop, never an orphaned node.

The first of these signals raises :class:`StopRequested` in the launcher's main thread (where
Python runs signal handlers), wherever it is: the run then unwinds to the stop of the nodes.
While the nodes are being stopped (:func:`stopping`), a signal raises nothing, since an exception
in the middle of the stop is what would orphan the nodes not yet stopped; a repeated signal only
asks for haste (:func:`hurried`): the nodes still running are killed at once, but the recorder
is still stopped cleanly so that the bag is closed.
"""

from __future__ import annotations

import contextlib
import signal
import sys
from collections.abc import Iterator
from types import FrameType

__all__ = ['STOP_SIGNALS', 'StopRequested', 'exit_code', 'hurried', 'install', 'requested',
           'stopping']

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class StopRequested(KeyboardInterrupt):
    """A stop signal arrived; ``signum`` says which.

    A KeyboardInterrupt, so that code that already cleans up after Ctrl-C does so for SIGTERM
    and SIGHUP too.
    """

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class _State:
    stopping = 0
    """Depth of :func:`stopping` blocks."""
    requested: int | None = None
    """The first stop signal received."""
    repeats = 0
    """Stop signals after the first."""


_state = _State()


def _handle(signum: int, frame: FrameType | None) -> None:
    del frame
    if _state.requested is None:
        _state.requested = signum
        if not _state.stopping:
            raise StopRequested(signum)
        return
    _state.repeats += 1
    if _state.repeats == 1:
        _say(f'teleop-launch: {signal.Signals(signum).name} again: killing the nodes still '
             'running (the recorder is still closed cleanly)')


def _say(text: str) -> None:
    # After SIGHUP the terminal may be gone; the stop must go on all the same.
    with contextlib.suppress(OSError, ValueError):
        print(text, file=sys.stderr, flush=True)


def install() -> None:
    """Route :data:`STOP_SIGNALS` to the orderly stop (call once, from the main thread)."""
    _state.stopping, _state.requested, _state.repeats = 0, None, 0
    for sig in STOP_SIGNALS:
        signal.signal(sig, _handle)


@contextlib.contextmanager
def stopping() -> Iterator[None]:
    """While this block runs, stop signals raise nothing (they only make :func:`hurried` true)."""
    _state.stopping += 1
    try:
        yield
    finally:
        _state.stopping -= 1


def hurried() -> bool:
    """Whether a second stop signal has arrived."""
    return _state.repeats > 0


def requested() -> int | None:
    """The first stop signal received since :func:`install`, if any."""
    return _state.requested


def exit_code(signum: int) -> int:
    """The shell's convention for a process ended by ``signum``: 128 + its number."""
    return 128 + signum
