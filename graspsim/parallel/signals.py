"""SIGTERM as an interruption: a sweep asked to stop records where it stopped, like Ctrl-C.

Inside :func:`terminate_interrupts` a SIGTERM raises :class:`Terminated` (a
``KeyboardInterrupt``) in the main thread, so the same cleanup runs for
``kill PID`` as for Ctrl-C: workers are stopped, the run is marked
``interrupted`` and the rows already finished stay stored. Further SIGTERMs
during that cleanup are ignored. Outside the main thread it does nothing.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager


class Terminated(KeyboardInterrupt):
    """The process received SIGTERM."""


@contextmanager
def terminate_interrupts():
    """Within the block, SIGTERM raises :class:`Terminated` once (then is ignored until the block ends)."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "SIGTERM"):
        yield
        return

    def handler(signum, frame):
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # one interruption; cleanup must not be cut short
        raise Terminated("SIGTERM")

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def interrupt_kind(exc: BaseException) -> tuple[str, int]:
    """(what stopped it, exit status) for an interruption: SIGTERM -> 143, Ctrl-C -> 130."""
    return ("SIGTERM", 143) if isinstance(exc, Terminated) else ("Ctrl-C", 130)
