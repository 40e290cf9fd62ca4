"""Live streams to the rerun viewer with rerun's own gRPC transport (``--spawn``, ``--connect``, ``--serve``).

A :class:`LiveTarget` is opened once per command and gives the gRPC URL every
:class:`graspsim.record.Recorder` of that command streams to (``Recorder(..., stream=url)``),
beside its ``.rrd`` file: one recording, several sinks (``rr.FileSink`` + ``rr.GrpcSink``).

- ``spawn``: a native viewer started on this machine, listening on loopback ``grpc_port``;
- ``connect``: a viewer (or server) already running at ``url``;
- ``serve``: rerun's server started as a child process (``rerun --serve-web``): a gRPC
  proxy on ``bind:grpc_port`` that keeps everything it receives (a browser opened late
  sees the whole run) and the web viewer on ``bind:web_port``; :meth:`LiveTarget.wait`
  keeps it up until Ctrl-C.
"""

from __future__ import annotations

import socket
import sys
from dataclasses import dataclass, field
from urllib.parse import quote, urlsplit

from graspsim.errors import InvalidInputError
from graspsim.record.viewer import ViewerError, port_open

#: rerun's default gRPC port and address, and its default web viewer port
DEFAULT_GRPC_PORT = 9876
DEFAULT_URL = f"rerun+http://127.0.0.1:{DEFAULT_GRPC_PORT}/proxy"
DEFAULT_WEB_PORT = 9090
SCHEMES = ("rerun", "rerun+http", "rerun+https")
#: memory the --serve server keeps for late viewers (oldest data dropped beyond it; static data never)
SERVER_MEMORY = "2GiB"


def grpc_url(host: str, port: int) -> str:
    """``rerun+http://HOST:PORT/proxy``."""
    return f"rerun+http://{host}:{int(port)}/proxy"


def web_viewer_url(host: str, grpc_port: int, web_port: int) -> str:
    """The address to open in a browser: the web viewer, connected to the gRPC server."""
    shown = socket.gethostname() if host in ("0.0.0.0", "::") else host
    return f"http://{shown}:{int(web_port)}/?url={quote(grpc_url(shown, grpc_port), safe='')}"


def check_url(url: str) -> tuple[str, int]:
    """Host and port of a rerun gRPC URL; :class:`InvalidInputError` for a malformed one."""
    parts = urlsplit(url)
    if parts.scheme not in SCHEMES or parts.path.rstrip("/") != "/proxy" or not parts.hostname:
        raise InvalidInputError(f"--connect {url!r}: not a rerun gRPC URL; accepted: "
                                f"{' / '.join(s + '://HOST:PORT/proxy' for s in SCHEMES)} (default {DEFAULT_URL})")
    try:
        port = parts.port or (443 if parts.scheme == "rerun+https" else DEFAULT_GRPC_PORT)
    except ValueError as exc:
        raise InvalidInputError(f"--connect {url!r}: bad port ({exc})") from None
    return parts.hostname, int(port)


def check_free(host: str, port: int, option: str) -> None:
    """:class:`ViewerError` naming ``option`` when ``host:port`` cannot be bound (taken)."""
    if not 0 < int(port) < 65536:
        raise InvalidInputError(f"{option} {port}: accepted 1-65535")
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, int(port)))
        except OSError as exc:
            raise ViewerError(f"cannot listen on {host}:{port} ({exc.strerror}); choose another {option}") from None


@dataclass
class LiveTarget:
    """Where the recordings of one command stream to. mode : 'spawn', 'connect' or 'serve'.

    url : the gRPC URL the recorders connect to. web_url : the browser address (serve only).
    """

    mode: str
    url: str
    web_url: str | None = None
    _proc: object = field(default=None, repr=False)   # the viewer / server process started for it

    def wait(self, out=None) -> None:
        """``serve``: keep the server and the web viewer up until Ctrl-C; then close. Others: return."""
        if self.mode != "serve":
            return
        out = out or sys.stderr
        print(f"still serving: open {self.web_url} (Ctrl-C to stop)", file=out, flush=True)
        try:
            self._proc.wait()
            print(f"the web viewer server ended (status {self._proc.returncode})", file=out, flush=True)
        except KeyboardInterrupt:
            print("stopped serving", file=out, flush=True)
        finally:
            self.close()

    def close(self) -> None:
        """Stop the server this target started (``serve``); a spawned viewer stays open."""
        if self.mode == "serve" and self._proc is not None:
            _stop(self._proc)


def connect(url: str = DEFAULT_URL, timeout: float = 2.0) -> LiveTarget:
    """A running viewer or server at ``url``: checked to accept connections (:class:`ViewerError` if not)."""
    host, port = check_url(url)
    if not port_open(host, port, timeout=timeout):
        raise ViewerError(f"nothing listens at {url}: start a viewer there first (`rerun`), or use --spawn "
                          f"(a local viewer) or --serve (the web viewer, for a headless machine)")
    return LiveTarget("connect", url)


def spawn(port: int = DEFAULT_GRPC_PORT) -> LiveTarget:
    """A native viewer on this machine (reused when one already listens on ``port``)."""
    from graspsim.record.viewer import spawn_live_viewer

    proc = spawn_live_viewer(port)
    return LiveTarget("spawn", grpc_url("127.0.0.1", port), _proc=proc)


def serve(bind: str = "127.0.0.1", grpc_port: int = DEFAULT_GRPC_PORT, web_port: int = DEFAULT_WEB_PORT,
          timeout: float = 20.0) -> LiveTarget:
    """Start rerun's own server (``rerun --serve-web``: a gRPC proxy on ``bind:grpc_port`` keeping what
    it receives, and the web viewer on ``bind:web_port``) as a child process, for the recorders to
    stream to. It is stopped by :meth:`LiveTarget.close` (after :meth:`LiveTarget.wait`) or when
    this process exits."""
    import atexit
    import subprocess
    import time

    from graspsim.record.viewer import _executable

    check_free(bind, grpc_port, "--grpc-port")
    check_free(bind, web_port, "--web-port")
    proc = subprocess.Popen([str(_executable()), "--serve-web", "--bind", bind, "--port", str(int(grpc_port)),
                             "--web-viewer-port", str(int(web_port)), "--server-memory-limit", SERVER_MEMORY],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    atexit.register(_stop, proc)
    local = "127.0.0.1" if bind in ("0.0.0.0", "::") else bind
    t_end = time.monotonic() + timeout
    while not (port_open(local, grpc_port, 0.2) and port_open(local, web_port, 0.2)):
        if proc.poll() is not None or time.monotonic() > t_end:
            _stop(proc)
            raise ViewerError(f"the rerun web viewer server did not start on {bind} ports {grpc_port} / {web_port} "
                              f"(`rerun --serve-web` exit status {proc.returncode}); choose another --grpc-port / "
                              f"--web-port")
        time.sleep(0.1)
    return LiveTarget("serve", grpc_url(local, grpc_port), web_viewer_url(bind, grpc_port, web_port), _proc=proc)


def _stop(proc) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except Exception:  # noqa: BLE001 - still running: kill it
            proc.kill()
