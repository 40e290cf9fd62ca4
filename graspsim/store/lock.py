"""The lock of a sweep folder: one live ``graspsim sweep`` per ``--out`` at a time.

``DIR/sweep.lock`` holds who has the folder (pid, host, start time, command)
and is locked with ``fcntl.flock`` while a sweep runs. A second sweep on the
same folder finds the lock taken and is refused with a
:class:`~graspsim.errors.SweepLockedError` naming the folder and the holder.
The kernel releases a flock when its process dies, however it dies (SIGKILL
included), so the lock of a killed sweep is stale at once: the next sweep
takes it over and rewrites the holder. The file itself is never deleted
(deleting a lock file races with a process that has just opened it); it is a
few bytes beside the store. Where ``fcntl`` is missing (Windows) the lock is a
no-op.
"""

from __future__ import annotations

import json
import os
import socket
import sys
from datetime import datetime, timezone
from pathlib import Path

from graspsim.errors import SweepLockedError
from graspsim.output_errors import output_error

LOCKNAME = "sweep.lock"

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None


class SweepLock:
    """The lock on sweep folder ``folder``: :meth:`acquire` (or ``with``), :meth:`release`."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCKNAME
        self._fh = None

    def holder(self) -> dict:
        """What the lock file says about its last holder (empty when unreadable)."""
        try:
            return json.loads(self.path.read_text(encoding="utf-8") or "{}")
        except (OSError, ValueError):
            return {}

    def acquire(self, command: str = "") -> "SweepLock":
        """Take the lock, or raise SweepLockedError naming the live holder."""
        try:
            fh = open(self.path, "a+", encoding="utf-8")
        except OSError as exc:
            raise output_error("the lock file", self.path, exc, "a --out folder this user can write") from exc
        if fcntl is not None:
            try:
                fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                fh.close()
                h = self.holder()
                who = (f"pid {h.get('pid', '?')} on {h.get('host', '?')}, started {h.get('started', '?')}"
                       if h else "a process that has not written its name yet")
                raise SweepLockedError(
                    f"--out {self.folder} is in use by another graspsim sweep ({who}); accepted: wait for it "
                    "to end or stop it (its rows are kept), or choose another --out"
                ) from None
        info = {"pid": os.getpid(), "host": socket.gethostname(),
                "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                "command": command or " ".join(sys.argv)}
        try:
            fh.seek(0)
            fh.truncate()
            fh.write(json.dumps(info) + "\n")
            fh.flush()
        except OSError as exc:
            fh.close()
            raise output_error("the lock file", self.path, exc, "a --out folder this user can write") from exc
        self._fh = fh
        return self

    def release(self) -> None:
        """Let go of the lock (the file stays)."""
        if self._fh is not None:
            try:
                if fcntl is not None:
                    fcntl.flock(self._fh.fileno(), fcntl.LOCK_UN)
            finally:
                self._fh.close()
                self._fh = None

    def __enter__(self) -> "SweepLock":
        return self.acquire() if self._fh is None else self

    def __exit__(self, *exc) -> None:
        self.release()
