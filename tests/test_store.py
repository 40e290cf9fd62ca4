"""The results store: append-only, one row per (scenario, step), crash-safe, summary and CSV export."""

import csv
import math
import os
import subprocess
import sys
import textwrap

import pytest

from graspsim.errors import InvalidInputError
from graspsim.store import FILENAME, ResultStore, ScenarioInfo, StepOutcome, export_csv, format_summary, summarize

INFO = ScenarioInfo(hash="a" * 64, name="alpha", source=None, step_kind="measure", steps_total=4,
                    parameters=("s",), columns=("measure", "force_closure", "note"), units={"measure": "N"})
OTHER = ScenarioInfo(hash="b" * 64, name="beta", source="x.toml", step_kind="robot", steps_total=2,
                     parameters=("t",), columns=("measure", "reach"), units={})


def outcome(h, i, value=None, error=None):
    res = None if error else {"measure": value, "force_closure": value > 0, "note": f"n{i}"}
    return StepOutcome(h, i, {"s": 0.001 * i}, res, error, 1.5, "host:1")


def test_rows_round_trip_and_are_never_doubled(tmp_path):
    with ResultStore.open(tmp_path / "out") as st:
        st.add_scenario(INFO)
        st.add_scenario(INFO)  # again: no-op
        assert st.add(outcome(INFO.hash, 0, 0.25))
        assert st.add(outcome(INFO.hash, 2, -0.5))
        assert not st.add(outcome(INFO.hash, 2, 99.0))  # same (scenario, step): ignored, first one kept
        assert st.add(outcome(INFO.hash, 3, error="UnreachableError: target out of reach"))
        assert st.add(StepOutcome(INFO.hash, 1, {"s": 0.001}, {"measure": float("nan")}, None, 0.1, "h:2"))
    with ResultStore.open(tmp_path / "out", create=False) as st:
        assert [i.name for i in st.scenarios()] == ["alpha"]
        assert st.scenarios()[0] == INFO
        assert st.finished_steps(INFO.hash) == {0, 1, 2, 3}
        rows = {r.step: r for r in st.rows(INFO.hash)}
        assert rows[0].result == {"measure": 0.25, "force_closure": True, "note": "n0"}
        assert rows[2].result["measure"] == -0.5
        assert math.isnan(rows[1].result["measure"])
        assert rows[3].result is None and rows[3].failed and "out of reach" in rows[3].error
        assert rows[0].params == {"s": 0.0} and rows[0].worker == "host:1"
        assert st.counts(INFO.hash) == (4, 1, pytest.approx(4.6))


def test_folder_policy(tmp_path):
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    with pytest.raises(InvalidInputError, match="not empty"):
        ResultStore.open(tmp_path / "busy")
    with pytest.raises(InvalidInputError, match="no results store"):
        ResultStore.open(tmp_path / "missing", create=False)
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / FILENAME).write_bytes(b"garbage" * 100)
    with pytest.raises(InvalidInputError, match="not a graspsim results store"):
        ResultStore.open(tmp_path / "junk")


def test_summary_and_csv(tmp_path):
    with ResultStore.open(tmp_path) as st:
        st.add_scenario(INFO)
        st.add_scenario(OTHER)
        st.add(outcome(INFO.hash, 1, 0.5))
        st.add(outcome(INFO.hash, 0, 0.75))
        st.add(outcome(INFO.hash, 2, error="ValueError: degenerate grasp"))
        st.add(StepOutcome(OTHER.hash, 0, {"t": 2.0}, {"measure": 1.0, "reach": 0.3}, None, 2.0, "h:3"))
        sums = {s.name: s for s in summarize(st)}
        assert (sums["alpha"].done, sums["alpha"].failed, sums["alpha"].remaining) == (3, 1, 1)
        assert (sums["beta"].done, sums["beta"].remaining) == (1, 1)
        table = format_summary(list(sums.values()))
        assert "alpha" in table and table.splitlines()[-1].split()[:4] == ["total", "6", "4", "1"]
        n = export_csv(st, tmp_path / "all.csv")
    assert n == 4
    with (tmp_path / "all.csv").open() as fh:
        lines = list(csv.DictReader(fh))
    assert list(lines[0]) == ["scenario", "scenario_hash", "step", "s", "t", "measure", "force_closure", "note",
                              "reach", "error", "step_ms"]
    assert [(r["scenario"], r["step"]) for r in lines] == [("alpha", "0"), ("alpha", "1"), ("alpha", "2"),
                                                           ("beta", "0")]
    assert lines[0]["measure"] == "0.75" and lines[0]["force_closure"] == "1" and lines[0]["t"] == ""
    assert lines[2]["error"] == "ValueError: degenerate grasp" and lines[2]["measure"] == ""
    assert lines[3]["reach"] == "0.3" and lines[3]["s"] == "" and lines[3]["t"] == "2.0"


CHILD = textwrap.dedent("""
    import os, signal, sys
    from graspsim.store import ResultStore, ScenarioInfo, StepOutcome
    st = ResultStore.open(sys.argv[1])
    st.add_scenario(ScenarioInfo("c" * 64, "k", None, "measure", 100, ("s",), ("measure",)))
    for i in range(int(sys.argv[2])):
        st.add(StepOutcome("c" * 64, i, {"s": float(i)}, {"measure": float(i)}, None, 0.0, "w"))
    conn = st._conn
    conn.execute("BEGIN")  # an open transaction with rows in it when the process dies
    for i in range(50, 60):
        conn.execute("INSERT INTO rows (scenario_hash, step, params, result, error, step_ms, worker, finished) "
                     "VALUES (?, ?, '{}', '{}', NULL, 0, 'w', 0)", ("c" * 64, i))
    os.kill(os.getpid(), signal.SIGKILL)
""")


@pytest.mark.skipif(not hasattr(os, "kill") or sys.platform == "win32", reason="needs SIGKILL")
def test_sigkill_keeps_committed_rows_and_drops_the_open_transaction(tmp_path):
    proc = subprocess.run([sys.executable, "-c", CHILD, str(tmp_path), "7"], capture_output=True)
    assert proc.returncode == -9
    with ResultStore.open(tmp_path) as st:
        assert st.finished_steps("c" * 64) == set(range(7))
        assert st.add(StepOutcome("c" * 64, 55, {}, {"measure": 1.0}, None, 0.0, "w"))  # store still writable
