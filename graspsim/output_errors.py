"""One wording for outputs that cannot be written: an OSError on an output path -> OutputError.

Used by ``graspsim run`` (``--out``), ``graspsim sweep`` (the results store,
its lock), ``graspsim results`` (the CSV) and ``graspsim measure --rrd``: one
line naming the path, what was wrong and what is accepted.
"""

from __future__ import annotations

from pathlib import Path

from graspsim.errors import OutputError


def why(exc: BaseException, path: str | Path = "") -> str:
    """What went wrong, in a few words: the OS's reason and, when it is another path, that path."""
    reason = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
    if isinstance(exc, NotADirectoryError):
        reason = "a part of the path is a file, not a folder"
    elif isinstance(exc, FileExistsError):
        reason = "a file is where a folder is needed" + (f" ({exc.filename})" if exc.filename else "")
    elif getattr(exc, "filename", None) and str(exc.filename) != str(path):
        reason = f"{reason} ({exc.filename})"
    return reason


def output_error(what: str, path: str | Path, exc: BaseException,
                 accepted: str = "a folder this user can write") -> OutputError:
    """``cannot write WHAT PATH: REASON; accepted: ACCEPTED`` (raise it ``from exc``)."""
    return OutputError(f"cannot write {what} {path}: {why(exc, path)}; accepted: {accepted}")
