"""Find recordings and open them in the rerun viewer (the ``rerun`` executable of this environment).

Nothing here runs at import; :func:`spawn_viewer` is the only function that starts
a process (tests patch it).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from graspsim.errors import InvalidInputError

#: the recording a run folder holds (``graspsim run --out DIR`` writes it)
RUN_FILE = "run.rrd"


def resolve_recordings(target: str | Path) -> list[Path]:
    """The ``.rrd`` files ``target`` names: a ``.rrd`` file, or a run folder.

    A run folder gives its ``run.rrd``; a folder without one (e.g. a ``graspsim replay``
    or ``paper`` folder) gives every ``.rrd`` below it, sorted.
    """
    p = Path(target)
    if p.is_file():
        if p.suffix != ".rrd":
            raise InvalidInputError(f"{p} is not a rerun recording; accepted: a .rrd file or a run folder")
        return [p]
    if p.is_dir():
        if (p / RUN_FILE).is_file():
            return [p / RUN_FILE]
        found = sorted(p.rglob("*.rrd"))
        if found:
            return found
        raise InvalidInputError(
            f"{p} holds no recording ({RUN_FILE} or any .rrd); record one with "
            "`graspsim run SCENARIO --out DIR` (recording is on by default) or `graspsim measure GRASP --rrd FILE`")
    raise InvalidInputError(f"{p} does not exist; accepted: a .rrd file or a run folder holding {RUN_FILE}")


def rerun_executable() -> Path | None:
    """The ``rerun`` command-line tool: next to this Python (the venv's ``bin``), else on PATH; None if absent."""
    here = Path(sys.executable).parent / "rerun"
    if here.is_file():
        return here
    found = shutil.which("rerun")
    return Path(found) if found else None


def spawn_viewer(files: list[Path]) -> subprocess.Popen:
    """Start the rerun viewer on ``files`` (detached; returns the process)."""
    exe = rerun_executable()
    if exe is None:
        raise InvalidInputError("the rerun viewer is not installed; install it with `pip install rerun-sdk`")
    return subprocess.Popen([str(exe), *map(str, files)])
