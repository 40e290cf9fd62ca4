"""The results store of a sweep folder: one SQLite file, append-only, one row per (scenario hash, step).

``DIR/results.sqlite`` (stdlib sqlite3, WAL journal) has three tables:

- ``scenarios``: one line per scenario ever swept into DIR (hash, name, file, step kind,
  total steps, parameter names, result columns, units);
- ``rows``: one line per finished step, ``UNIQUE(scenario_hash, step)``: the sweep parameters
  and the step's row as JSON, the error text when it failed (then ``result`` is NULL), the
  step's wall time [ms], the worker (``host:pid``) and when it finished (Unix time [s]);
- ``runs``: one line per invocation (start, end, status, executor, workers, counts).

Only one process writes (the sweep's parent); each row is its own transaction,
committed as it arrives. With WAL and ``synchronous=NORMAL`` a committed row
survives the process being killed at any moment (SIGKILL included), and an
interrupted transaction is rolled back on the next open, so the file is never
half-written. (A power cut may lose the last few commits, never corrupt the file.)
``INSERT OR IGNORE`` on the unique key means a row is never doubled.
"""

from __future__ import annotations

import json
import socket
import sqlite3
import time
from collections.abc import Iterator
from pathlib import Path

from graspsim.errors import InvalidInputError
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
    skipped INTEGER DEFAULT 0, wall_s REAL);
"""


def _dumps(value) -> str:
    return json.dumps(value, allow_nan=True, separators=(",", ":"))


class ResultStore:
    """An open results store (see module docstring). Use as a context manager, or call :meth:`close`."""

    def __init__(self, path: Path, conn: sqlite3.Connection) -> None:
        self.path = path
        self._conn = conn

    # ------------------------------------------------------------------ opening
    @classmethod
    def open(cls, folder: str | Path, create: bool = True) -> "ResultStore":
        """Open the store in ``folder`` (creating folder and file when ``create``).

        A folder that is not empty and holds no store is refused, so a mistyped ``--out``
        never mixes results with unrelated files.
        """
        folder = Path(folder)
        path = folder / FILENAME
        if folder.exists() and not folder.is_dir():
            raise InvalidInputError(f"{folder} is a file, not a folder")
        if not path.is_file():
            if not create:
                raise InvalidInputError(f"{folder} holds no results store ({FILENAME}); run `graspsim sweep` first")
            if folder.is_dir() and any(folder.iterdir()):
                raise InvalidInputError(
                    f"--out {folder} is not empty and holds no {FILENAME}; choose a new or empty folder "
                    "(an existing sweep folder is resumed)"
                )
            folder.mkdir(parents=True, exist_ok=True)
        conn = sqlite3.connect(path, isolation_level=None, timeout=30.0)
        try:
            conn.execute("PRAGMA journal_mode=WAL")
            conn.execute("PRAGMA synchronous=NORMAL")
            conn.executescript(_SCHEMA)
            conn.execute("INSERT OR IGNORE INTO meta VALUES ('format', ?)", (str(FORMAT),))
            fmt = int(conn.execute("SELECT value FROM meta WHERE key = 'format'").fetchone()[0])
        except sqlite3.DatabaseError as exc:
            conn.close()
            raise InvalidInputError(f"{path} is not a graspsim results store: {exc}") from exc
        if fmt > FORMAT:
            conn.close()
            raise InvalidInputError(f"{path} has store format {fmt}; this graspsim reads format {FORMAT} and older")
        return cls(path, conn)

    def close(self) -> None:
        self._conn.close()

    def __enter__(self) -> "ResultStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ writing
    def add_scenario(self, info: ScenarioInfo) -> None:
        """Record a scenario (a no-op when its hash is already there)."""
        self._conn.execute(
            "INSERT OR IGNORE INTO scenarios VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (info.hash, info.name, info.source, info.step_kind, info.steps_total, _dumps(list(info.parameters)),
             _dumps(list(info.columns)), _dumps(dict(info.units)), time.time()),
        )

    def add(self, outcome: StepOutcome) -> bool:
        """Append one finished step, committed at once; False when that (scenario, step) was already stored."""
        cur = self._conn.execute(
            "INSERT OR IGNORE INTO rows (scenario_hash, step, params, result, error, step_ms, worker, finished) "
            "VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            (outcome.scenario_hash, int(outcome.step), _dumps(dict(outcome.params)),
             None if outcome.result is None else _dumps(dict(outcome.result)), outcome.error,
             float(outcome.step_ms), outcome.worker, time.time()),
        )
        return cur.rowcount == 1

    def start_run(self, executor: str, workers: int, command: str) -> int:
        """Record the start of an invocation; returns its run id."""
        cur = self._conn.execute(
            "INSERT INTO runs (started, status, executor, workers, command) VALUES (?, 'running', ?, ?, ?)",
            (time.time(), executor, workers, command),
        )
        return int(cur.lastrowid)

    def end_run(self, run_id: int, status: str, done: int, failed: int, skipped: int, wall_s: float) -> None:
        """Record how invocation ``run_id`` ended (``complete``, ``interrupted``, ``failed: ...``)."""
        self._conn.execute(
            "UPDATE runs SET ended = ?, status = ?, done = ?, failed = ?, skipped = ?, wall_s = ? WHERE id = ?",
            (time.time(), status, done, failed, skipped, wall_s, run_id),
        )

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


def worker_name() -> str:
    """``host:pid`` of this process, recorded with each row."""
    import os

    return f"{socket.gethostname()}:{os.getpid()}"
