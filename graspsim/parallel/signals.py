"""SIGTERM as an interruption: a sweep asked to stop records where it stopped, like Ctrl-C.

Inside :func:`terminate_interrupts` a SIGTERM raises :class:`Terminated` (a
``KeyboardInterrupt``) in the main thread, so the same cleanup runs for
``kill PID`` as for Ctrl-C: workers are stopped, the run is marked
``interrupted`` and the rows already finished stay stored. Further SIGTERMs
during that cleanup are ignored. Outside the main thread it does nothing.

Inside :func:`held_interrupts` (within :func:`terminate_interrupts`) an interruption,
SIGTERM or Ctrl-C, waits until the block ends: the runner writes a row and counts it
in one such block, so ``meta.json``'s count is always the rows in the file. An
interruption whose exception Python ignored (its handler ran inside a destructor) is
raised again at the end of the next such block, once per step, so it is never lost.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager


class Terminated(KeyboardInterrupt):
    """The process received SIGTERM."""


#: interruptions held back by held_interrupts: its depth and the first one that came
_HELD: dict = {"depth": 0, "pending": None}


def _interrupt(exc: BaseException) -> None:
    """Raise ``exc`` now, or within a held_interrupts block at its end. It is also kept until then
    either way: a handler that runs inside a destructor (``__del__``) raises where Python ignores
    the exception, and the next held block's end raises it again instead of losing it."""
    if _HELD["pending"] is None:
        _HELD["pending"] = exc
    if _HELD["depth"] == 0:
        raise exc


@contextmanager
def held_interrupts():
    """Within the block an interruption (inside :func:`terminate_interrupts`) waits for its end."""
    _HELD["depth"] += 1
    try:
        yield
    finally:
        _HELD["depth"] -= 1
    if _HELD["depth"] == 0 and _HELD["pending"] is not None:
        exc, _HELD["pending"] = _HELD["pending"], None
        raise exc


@contextmanager
def terminate_interrupts():
    """Within the block, SIGTERM raises :class:`Terminated` once (then is ignored until the block ends),
    and Ctrl-C raises ``KeyboardInterrupt`` as usual; both wait for the end of a :func:`held_interrupts`
    block."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "SIGTERM"):
        yield
        return

    def on_term(signum, frame):
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # one interruption; cleanup must not be cut short
        _interrupt(Terminated("SIGTERM"))

    def on_int(signum, frame):
        _interrupt(KeyboardInterrupt())

    previous = signal.signal(signal.SIGTERM, on_term)
    # Ctrl-C: only Python's own handler is replaced (a caller's handler or SIG_IGN is left alone)
    prev_int = signal.getsignal(signal.SIGINT)
    own_int = prev_int is signal.default_int_handler
    if own_int:
        signal.signal(signal.SIGINT, on_int)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
        if own_int:
            signal.signal(signal.SIGINT, prev_int)
        _HELD["pending"] = None


def interrupt_kind(exc: BaseException) -> tuple[str, int]:
    """(what stopped it, exit status) for an interruption: SIGTERM -> 143, Ctrl-C -> 130."""
    return ("SIGTERM", 143) if isinstance(exc, Terminated) else ("Ctrl-C", 130)
