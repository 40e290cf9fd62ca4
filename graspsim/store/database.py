"""The results store of a sweep folder: one SQLite file, append-only, one row per (scenario hash, step).

``DIR/results.sqlite`` (stdlib sqlite3, WAL journal) has three tables:

- ``scenarios``: one line per scenario ever swept into DIR (hash, name, file, step kind,
  total steps, parameter names, result columns, units);
- ``rows``: one line per finished step, ``UNIQUE(scenario_hash, step)``: the sweep parameters
  and the step's row as JSON, the error text when it failed (then ``result`` is NULL), the
  step's wall time [ms], the worker (``host:pid``) and when it finished (Unix time [s]);
- ``runs``: one line per invocation (start, end, status, executor, workers, counts, rows discarded
  because their step was already stored).

Only one process writes (the sweep's parent); each row is its own transaction,
committed as it arrives. With WAL and ``synchronous=NORMAL`` a committed row
survives the process being killed at any moment (SIGKILL included), and an
interrupted transaction is rolled back on the next open, so the file is never
half-written. (A power cut may lose the last few commits, never corrupt the file.)
``INSERT OR IGNORE`` on the unique key means a row is never doubled.

A folder that cannot be written, or a write that fails (a full disk, a
read-only file), is an :class:`~graspsim.errors.OutputError` naming the file;
reading (``graspsim results``) works on a read-only folder too.
"""

from __future__ import annotations

import json
import socket
import sqlite3
import time
from collections.abc import Iterator
from pathlib import Path

from graspsim.errors import InvalidInputError, OutputError
from graspsim.output_errors import output_error
from graspsim.store.lock import LOCKNAME
from graspsim.store.records import ScenarioInfo, StepOutcome

FILENAME = "results.sqlite"
FORMAT = 1

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS scenarios (
    scenario_hash TEXT PRIMARY KEY, name TEXT NOT NULL, source TEXT, step_kind TEXT NOT NULL,
    steps_total INTEGER NOT NULL, parameters TEXT NOT NULL, columns TEXT NOT NULL, units TEXT NOT NULL,
    added REAL NOT NULL);
CREATE TABLE IF NOT EXISTS rows (
    id INTEGER PRIMARY KEY, scenario_hash TEXT NOT NULL, step INTEGER NOT NULL, params TEXT NOT NULL,
    result TEXT, error TEXT, step_ms REAL NOT NULL, worker TEXT NOT NULL, finished REAL NOT NULL,
    UNIQUE (scenario_hash, step));
CREATE TABLE IF NOT EXISTS runs (
    id INTEGER PRIMARY KEY, started REAL NOT NULL, ended REAL, status TEXT NOT NULL, executor TEXT,
    workers INTEGER, command TEXT, done INTEGER DEFAULT 0, failed INTEGER DEFAULT 0,
    skipped INTEGER DEFAULT 0, wall_s REAL, discarded INTEGER DEFAULT 0);
"""


def _dumps(value) -> str:
    return json.dumps(value, allow_nan=True, separators=(",", ":"))


class ResultStore:
    """An open results store (see module docstring). Use as a context manager, or call :meth:`close`."""

    def __init__(self, path: Path, conn: sqlite3.Connection) -> None:
        self.path = path
        self._conn = conn

    # ------------------------------------------------------------------ opening
    @staticmethod
    def prepare_folder(folder: str | Path) -> Path:
        """Check that ``folder`` may hold a store and create it: new, empty, or holding a store already.

        A folder that is not empty and holds no store is refused (InvalidInputError), so a mistyped
        ``--out`` never mixes results with unrelated files; one that cannot be created is an OutputError.
        """
        folder = Path(folder)
        if folder.exists() and not folder.is_dir():
            raise InvalidInputError(f"--out {folder} is a file, not a folder; accepted: a new, empty or "
                                    "earlier sweep folder")
        if not (folder / FILENAME).is_file() and folder.is_dir():
            try:
                others = [p for p in folder.iterdir() if p.name != LOCKNAME]
            except OSError as exc:
                raise output_error("--out", folder, exc) from exc
            if others:
                raise InvalidInputError(
                    f"--out {folder} is not empty and holds no {FILENAME}; choose a new or empty folder "
                    "(an existing sweep folder is resumed)"
                )
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise output_error("--out", folder, exc, "a folder this user can write (new, empty, or an earlier "
                               "sweep's)") from exc
        return folder

    @classmethod
    def open(cls, folder: str | Path, create: bool = True, readonly: bool = False) -> "ResultStore":
        """Open the store in ``folder`` (creating folder and file when ``create``; see :meth:`prepare_folder`).

        readonly : open for reading only (works in a folder this user cannot write; implies not create).
        """
        folder = Path(folder)
        path = folder / FILENAME
        if folder.exists() and not folder.is_dir():
            raise InvalidInputError(f"{folder} is a file, not a folder")
        if not path.is_file():
            if not create or readonly:
                raise InvalidInputError(f"{folder} holds no results store ({FILENAME}); run `graspsim sweep` first")
            cls.prepare_folder(folder)
        if readonly:
            return cls(path, cls._connect_readonly(path))
        try:
            conn = sqlite3.connect(path, isolation_level=None, timeout=30.0)
        except sqlite3.Error as exc:
            raise OutputError(f"cannot open the results store {path}: {exc}; accepted: a folder this user can "
                              "write") from exc
        try:
            conn.execute("PRAGMA journal_mode=WAL")
            conn.execute("PRAGMA synchronous=NORMAL")
            conn.executescript(_SCHEMA)
            conn.execute("INSERT OR IGNORE INTO meta VALUES ('format', ?)", (str(FORMAT),))
            fmt = int(conn.execute("SELECT value FROM meta WHERE key = 'format'").fetchone()[0])
            cols = {r[1] for r in conn.execute("PRAGMA table_info(runs)")}
            if "discarded" not in cols:  # a store written before the column existed
                conn.execute("ALTER TABLE runs ADD COLUMN discarded INTEGER DEFAULT 0")
        except sqlite3.OperationalError as exc:
            conn.close()
            if _is_write_error(exc):
                raise OutputError(f"cannot write the results store {path}: {exc}; accepted: a folder and file "
                                  "this user can write (`graspsim results` reads a read-only one)") from exc
            raise InvalidInputError(f"{path} is not a graspsim results store: {exc}") from exc
        except sqlite3.DatabaseError as exc:
            conn.close()
            raise InvalidInputError(f"{path} is not a graspsim results store: {exc}") from exc
        if fmt > FORMAT:
            conn.close()
            raise InvalidInputError(f"{path} has store format {fmt}; this graspsim reads format {FORMAT} and older")
        return cls(path, conn)

    @staticmethod
    def _connect_readonly(path: Path) -> sqlite3.Connection:
        """Read-only connection; in a folder that cannot be written, an immutable one (no WAL files needed)."""
        last: Exception | None = None
        for uri in (f"{path.resolve().as_uri()}?mode=ro", f"{path.resolve().as_uri()}?immutable=1"):
            try:
                conn = sqlite3.connect(uri, uri=True, isolation_level=None, timeout=30.0)
                conn.execute("SELECT value FROM meta WHERE key = 'format'").fetchone()
                return conn
            except sqlite3.OperationalError as exc:
                last = exc
            except sqlite3.DatabaseError as exc:
                raise InvalidInputError(f"{path} is not a graspsim results store: {exc}") from exc
        raise InvalidInputError(f"cannot read the results store {path}: {last}")

    def _write(self, sql: str, args: tuple = ()) -> sqlite3.Cursor:
        try:
            return self._conn.execute(sql, args)
        except sqlite3.OperationalError as exc:
            raise OutputError(f"cannot write the results store {self.path}: {exc}; the rows stored so far are "
                              "kept (free space or fix the permissions, then rerun to resume)") from exc

    def close(self) -> None:
        self._conn.close()

    def __enter__(self) -> "ResultStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ writing
    def add_scenario(self, info: ScenarioInfo) -> None:
        """Record a scenario (a no-op when its hash is already there)."""
        self._write(
            "INSERT OR IGNORE INTO scenarios VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (info.hash, info.name, info.source, info.step_kind, info.steps_total, _dumps(list(info.parameters)),
             _dumps(list(info.columns)), _dumps(dict(info.units)), time.time()),
        )

    def add(self, outcome: StepOutcome) -> bool:
        """Append one finished step, committed at once; False when that (scenario, step) was already stored."""
        cur = self._write(
            "INSERT OR IGNORE INTO rows (scenario_hash, step, params, result, error, step_ms, worker, finished) "
            "VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            (outcome.scenario_hash, int(outcome.step), _dumps(dict(outcome.params)),
             None if outcome.result is None else _dumps(dict(outcome.result)), outcome.error,
             float(outcome.step_ms), outcome.worker, time.time()),
        )
        return cur.rowcount == 1

    def start_run(self, executor: str, workers: int, command: str) -> int:
        """Record the start of an invocation; returns its run id."""
        cur = self._write(
            "INSERT INTO runs (started, status, executor, workers, command) VALUES (?, 'running', ?, ?, ?)",
            (time.time(), executor, workers, command),
        )
        return int(cur.lastrowid)

    def end_run(self, run_id: int, status: str, done: int, failed: int, skipped: int, wall_s: float,
                discarded: int = 0) -> None:
        """Record how invocation ``run_id`` ended (``complete``, ``interrupted``, ``failed: ...``)."""
        self._write(
            "UPDATE runs SET ended = ?, status = ?, done = ?, failed = ?, skipped = ?, wall_s = ?, discarded = ? "
            "WHERE id = ?",
            (time.time(), status, done, failed, skipped, wall_s, discarded, run_id),
        )

    def mark_killed_runs(self) -> int:
        """Runs still ``running`` while this process holds the folder's lock were killed: say so; how many."""
        cur = self._write("UPDATE runs SET status = 'killed' WHERE status = 'running' AND ended IS NULL")
        return cur.rowcount

    # ------------------------------------------------------------------ reading
    def finished_steps(self, scenario_hash: str) -> set[int]:
        """Indices of the steps of ``scenario_hash`` already stored (failed ones included)."""
        cur = self._conn.execute("SELECT step FROM rows WHERE scenario_hash = ?", (scenario_hash,))
        return {int(r[0]) for r in cur}

    def scenarios(self) -> list[ScenarioInfo]:
        """Every scenario recorded, in the order they were first swept."""
        cur = self._conn.execute(
            "SELECT scenario_hash, name, source, step_kind, steps_total, parameters, columns, units "
            "FROM scenarios ORDER BY added, rowid")
        return [ScenarioInfo(hash=h, name=n, source=s, step_kind=k, steps_total=t, parameters=tuple(json.loads(p)),
                             columns=tuple(json.loads(c)), units=json.loads(u))
                for h, n, s, k, t, p, c, u in cur]

    def rows(self, scenario_hash: str | None = None) -> Iterator[StepOutcome]:
        """Stored steps (of one scenario, or all), ordered by scenario then step."""
        sql = "SELECT scenario_hash, step, params, result, error, step_ms, worker FROM rows"
        args: tuple = ()
        if scenario_hash is not None:
            sql, args = sql + " WHERE scenario_hash = ?", (scenario_hash,)
        for h, step, params, result, error, ms, worker in self._conn.execute(sql + " ORDER BY scenario_hash, step",
                                                                               args):
            yield StepOutcome(h, int(step), json.loads(params), None if result is None else json.loads(result),
                              error, float(ms), worker)

    def counts(self, scenario_hash: str) -> tuple[int, int, float]:
        """(stored rows, failed rows, total step time [ms]) of one scenario."""
        n, failed, ms = self._conn.execute(
            "SELECT COUNT(*), COUNT(error), COALESCE(SUM(step_ms), 0) FROM rows WHERE scenario_hash = ?",
            (scenario_hash,)).fetchone()
        return int(n), int(failed), float(ms)

    def runs(self) -> list[dict]:
        """Every recorded invocation, oldest first, as dicts of the ``runs`` columns."""
        cur = self._conn.execute("SELECT * FROM runs ORDER BY id")
        names = [d[0] for d in cur.description]
        return [dict(zip(names, r)) for r in cur]


def _is_write_error(exc: sqlite3.OperationalError) -> bool:
    text = str(exc).lower()
    return any(w in text for w in ("readonly", "read-only", "unable to open", "disk i/o", "full", "permission"))


def worker_name() -> str:
    """``host:pid`` of this process, recorded with each row."""
    import os

    return f"{socket.gethostname()}:{os.getpid()}"
