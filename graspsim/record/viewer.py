"""Find recordings and open them in the rerun viewer (the ``rerun`` executable of this environment).

Nothing here runs at import; :func:`spawn_viewer`, :func:`spawn_live_viewer` and
:func:`serve_files` are the only functions that start a process (tests patch them).
A viewer that cannot open a window (no display) is a :class:`ViewerError` naming
``--serve`` (the web viewer, for headless machines) and ``--no-view``; so is a viewer
process that exits with an error within :data:`GRACE_S` seconds of its start.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from graspsim.errors import GraspsimError, InvalidInputError

#: the recording a run folder holds (``graspsim run --out DIR`` writes it)
RUN_FILE = "run.rrd"
#: seconds a freshly started viewer is watched for an early exit (a failed window)
GRACE_S = 1.5
#: what to do instead when no native viewer can start
HEADLESS_HINT = ("use --serve to serve the web viewer and open the printed URL in a browser (e.g. through "
                 "`ssh -L 9090:localhost:9090 -L 9876:localhost:9876 HOST`), or --no-view to record only "
                 "(open the .rrd files later with `graspsim view`)")


class ViewerError(GraspsimError):
    """The rerun viewer could not be started or reached (no display, nothing listening, a port taken)."""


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


def _executable() -> Path:
    """The program to start: the binary itself where ``rerun`` is rerun-sdk's Python launcher (which would
    stand between us and the viewer's exit status and signals)."""
    exe = rerun_executable()
    if exe is None:
        raise ViewerError("the rerun viewer is not installed; install it with `pip install rerun-sdk`")
    try:
        launcher = exe.read_bytes()[:400]
    except OSError:
        return exe
    if launcher.startswith(b"#!") and b"rerun_cli" in launcher:
        import importlib.util

        spec = importlib.util.find_spec("rerun_cli")
        if spec is not None and spec.origin is not None:
            binary = Path(spec.origin).parent / ("rerun.exe" if sys.platform.startswith("win") else "rerun")
            if binary.is_file():
                return binary
    return exe


def check_display(env=None) -> None:
    """Raise :class:`ViewerError` where a native window cannot open: Linux without DISPLAY / WAYLAND_DISPLAY."""
    env = os.environ if env is None else env
    if sys.platform.startswith("linux") and not (env.get("DISPLAY") or env.get("WAYLAND_DISPLAY")
                                                 or env.get("WAYLAND_SOCKET")):
        raise ViewerError(f"no display here (DISPLAY and WAYLAND_DISPLAY are unset): the rerun viewer cannot "
                          f"open a window; {HEADLESS_HINT}")


def _watch(proc: subprocess.Popen, what: str, grace: float | None = None) -> subprocess.Popen:
    """Wait up to ``grace`` s (default :data:`GRACE_S`) for ``proc`` to fail early; a non-zero exit is a
    :class:`ViewerError`."""
    try:
        code = proc.wait(timeout=GRACE_S if grace is None else grace)
    except subprocess.TimeoutExpired:
        return proc
    if code != 0:
        raise ViewerError(f"the rerun viewer ({what}) exited with status {code} right after its start "
                          f"(see its message above); {HEADLESS_HINT}")
    return proc


def spawn_viewer(files: list[Path]) -> subprocess.Popen:
    """Start the native rerun viewer on ``files`` (detached; returns the process).

    Raises :class:`ViewerError` without a display, or when the viewer exits with an error at once.
    """
    exe = _executable()
    check_display()
    return _watch(subprocess.Popen([str(exe), *map(str, files)]), "on " + ", ".join(map(str, files)))


def port_open(host: str, port: int, timeout: float = 1.0) -> bool:
    """Whether something accepts TCP connections at ``host:port``."""
    import socket

    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            return True
    except OSError:
        return False


def spawn_live_viewer(port: int, timeout: float = 20.0) -> subprocess.Popen | None:
    """Start a native viewer listening on loopback ``port`` for live streams; None if one already listens.

    Waits until it accepts connections (at most ``timeout`` s). :class:`ViewerError` without a
    display, when it exits early, or when it does not listen in time.
    """
    if port_open("127.0.0.1", port):
        return None
    exe = _executable()
    check_display()
    proc = subprocess.Popen([str(exe), "--port", str(int(port)), "--expect-data-soon"])
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        code = proc.poll()
        if code is not None:
            raise ViewerError(f"the rerun viewer exited with status {code} right after its start (see its "
                              f"message above); {HEADLESS_HINT}")
        if port_open("127.0.0.1", port, timeout=0.2):
            return proc
        time.sleep(0.1)
    proc.terminate()
    raise ViewerError(f"the rerun viewer did not listen on port {port} within {timeout:g} s; {HEADLESS_HINT}")


def serve_files(files: list[Path], *, bind: str = "127.0.0.1", grpc_port: int = 9876, web_port: int = 9090) -> int:
    """Serve ``files`` to the web viewer (``rerun --serve-web``) until Ctrl-C; returns the exit status."""
    from graspsim.record.live import check_free, web_viewer_url

    exe = _executable()
    check_free(bind, grpc_port, "--grpc-port")
    check_free(bind, web_port, "--web-port")
    print(f"open the web viewer at {web_viewer_url(bind, grpc_port, web_port)} (serving until Ctrl-C)", flush=True)
    proc = subprocess.Popen([str(exe), "--serve-web", "--bind", bind, "--port", str(int(grpc_port)),
                             "--web-viewer-port", str(int(web_port)), *map(str, files)])
    try:
        return proc.wait()
    except KeyboardInterrupt:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
        return 0
