"""Faults of sweeps and their outputs: unwritable outputs, damaged cache entries, killed and terminated sweeps
(no orphan process), two sweeps on one folder, rows discarded, the results CSV's single `error` column."""

import contextlib
import csv
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

import graspsim.commands.measure  # noqa: F401 - imported before dropping privileges (see unprivileged)
import graspsim.parallel.local  # noqa: F401
import graspsim.parallel.worker  # noqa: F401
import graspsim.record  # noqa: F401
import graspsim.sweep  # noqa: F401
import tqdm  # noqa: F401
from graspsim import ObjectWrenchSpace
from graspsim.cache import ARRAYS, OwsCache, checksum, ows_key
from graspsim.cli import main
from graspsim.errors import CacheWarning, OutputError, SweepLockedError
from graspsim.parallel import make_executor, run_sweeps
from graspsim.scenario import load_scenario
from graspsim.store import FILENAME, ResultStore, ScenarioInfo, StepOutcome, export_csv
from graspsim.store.lock import LOCKNAME, SweepLock

POSIX = pytest.mark.skipif(sys.platform == "win32", reason="needs POSIX signals, /proc and flock")

PLANAR = """
version = 1
name = "pinch"
[object]
shape = "rectangle"
params = {{ width = 0.1, height = 0.05 }}
[[contacts]]
point = [0.0, 0.025]
path = {{ parameter = "s1", direction = [1, 0] }}
[[contacts]]
point = [0.0, -0.025]
path = {{ parameter = "s2", direction = [-1, 0] }}
[sweep]
parameters = [{{ name = "s1", start = 0.0, stop = 0.04, steps = {n} }},
              {{ name = "s2", start = 0.0, stop = 0.04, steps = {n} }}]
"""

MESH = """
version = 1
name = "box"
[object]
mesh = "box.stl"
[[contacts]]
point = [0.02, 0.0, 0.0]
path = { parameter = "s", direction = [0, 1, 0] }
[[contacts]]
point = [-0.02, 0.0, 0.0]
[[contacts]]
point = [0.0, 0.015, 0.0]
[sweep]
parameters = [{ name = "s", start = -0.005, stop = 0.005, steps = 3 }]
"""


# ------------------------------------------------------------------ unwritable outputs
@pytest.fixture
def shared_dir():
    """A folder other users may read (the test drops its privileges when run as root), with an unwritable
    sub-folder ``ro``; removed afterwards."""
    d = Path(tempfile.mkdtemp(prefix="graspsim-faults-"))
    d.chmod(0o755)
    (d / "ro").mkdir()
    (d / "ro").chmod(0o555)
    (d / "s.toml").write_text(PLANAR.format(n=3))
    trimesh.creation.box(extents=(0.04, 0.03, 0.02)).export(d / "box.stl")
    (d / "m.toml").write_text(MESH)
    for p in d.iterdir():
        p.chmod(0o755 if p.is_dir() and p.name != "ro" else (0o555 if p.is_dir() else 0o644))
    yield d
    (d / "ro").chmod(0o755)
    shutil.rmtree(d, ignore_errors=True)


@contextlib.contextmanager
def unprivileged():
    """Permissions apply inside: as root (who may write anywhere) the effective user becomes nobody."""
    if os.geteuid() != 0:
        yield
        return
    # what the commands import lazily is imported first: nobody may not read root's Python install
    # (e.g. a pyenv under /root), and that is not what these tests are about
    import rerun  # noqa: F401

    os.setegid(65534)
    os.seteuid(65534)
    try:
        yield
    finally:
        os.seteuid(0)
        os.setegid(0)


def one_error_line(capsys, command):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"graspsim {command}: error: cannot write"), err
    return err[0]


@POSIX
def test_unwritable_outputs_are_one_line_errors(shared_dir, capsys):
    d = shared_dir
    (d / "afile").write_text("")
    # a part of --out that is a file: no privileges needed
    assert main(["run", str(d / "s.toml"), "--out", str(d / "afile" / "o"), "--no-progress", "--no-rrd"]) == 2
    assert "a part of the path is a file" in one_error_line(capsys, "run")
    assert main(["sweep", str(d / "s.toml"), "--out", str(d / "afile" / "o"), "--no-progress", "--workers", "1",
                 "--no-cache"]) == 2
    assert str(d / "afile" / "o") in one_error_line(capsys, "sweep")
    # folders this user cannot write
    with unprivileged():
        assert main(["run", str(d / "s.toml"), "--out", str(d / "ro" / "new"), "--no-progress", "--no-rrd"]) == 2
        line_run = one_error_line(capsys, "run")
        assert main(["run", str(d / "s.toml"), "--out", str(d / "ro"), "--no-progress", "--no-rrd"]) == 2
        line_run_existing = one_error_line(capsys, "run")
        assert main(["sweep", str(d / "s.toml"), "--out", str(d / "ro" / "new"), "--no-progress",
                     "--workers", "1", "--no-cache"]) == 2
        line_sweep = one_error_line(capsys, "sweep")
        assert main(["measure", str(d / "m.toml"), "--rrd", str(d / "ro" / "g.rrd")]) == 2
        line_measure = capsys.readouterr().err.strip()
    assert str(d / "ro" / "new") in line_run and "Permission denied" in line_run and "accepted:" in line_run
    assert str(d / "ro") in line_run_existing
    assert str(d / "ro" / "new") in line_sweep and "Permission denied" in line_sweep
    assert "cannot write --rrd" in line_measure and str(d / "ro" / "g.rrd") in line_measure
    assert len(line_measure.splitlines()) == 1
    assert list((d / "ro").iterdir()) == []


@POSIX
def test_read_only_store_is_refused_for_writing_and_read_for_results(shared_dir, capsys):
    d = shared_dir
    out = d / "store"
    assert main(["sweep", str(d / "s.toml"), "--out", str(out), "--no-progress", "--workers", "1",
                 "--no-cache"]) == 0
    capsys.readouterr()
    for p in [out, *out.iterdir()]:
        p.chmod(0o555 if p.is_dir() else 0o444)
    try:
        with unprivileged():
            # resuming needs to write: one line naming what cannot be written
            assert main(["sweep", str(d / "s.toml"), "--out", str(out), "--no-progress", "--workers", "1",
                         "--no-cache"]) == 2
            line = one_error_line(capsys, "sweep")
            # reading works; the CSV cannot go into the folder, with the way out named
            assert main(["results", str(out), "--no-csv"]) == 0
            summary = capsys.readouterr().out
            assert main(["results", str(out)]) == 2
            csv_line = one_error_line(capsys, "results")
    finally:
        for p in [out, *out.iterdir()]:
            p.chmod(0o755 if p.is_dir() else 0o644)
    assert str(out) in line
    assert "pinch" in summary and "runs: 1 (1 complete)" in summary
    assert "results.csv" in csv_line and "--csv FILE" in csv_line


@POSIX
def test_read_only_cache_warns_once_and_the_sweep_completes(shared_dir, capsys):
    d = shared_dir
    out = Path(tempfile.mkdtemp(prefix="graspsim-out-"))
    out.chmod(0o777)
    try:
        with unprivileged():
            code = main(["sweep", str(d / "m.toml"), "--out", str(out / "o"), "--no-progress", "--workers", "1",
                         "--cache", str(d / "ro" / "cache")])
        text = capsys.readouterr()
        assert code == 0, text.err
        lines = text.err.strip().splitlines()  # the CLI shows a GraspsimWarning as one line
        assert len(lines) == 1 and lines[0].startswith("graspsim sweep: warning: OWS cache folder"), lines
        assert str(d / "ro" / "cache") in lines[0] and "cannot be written" in lines[0]
        assert "3 step(s) done (0 failed)" in text.out
    finally:
        shutil.rmtree(out, ignore_errors=True)
    # a file where the cache folder should be: the same warning, no privileges needed
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        assert OwsCache(d / "s.toml").check_writable() is False
    assert [w.category for w in seen] == [CacheWarning]


# ------------------------------------------------------------------ cache integrity
def box(size=(0.04, 0.03, 0.02)):
    return trimesh.creation.box(extents=size)


def _entry_arrays(path):
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _rewrite(path, arrays, fix_checksum):
    if fix_checksum:
        arrays["checksum"] = np.array(checksum({n: arrays[n] for n in ARRAYS}, str(arrays["mode"]),
                                               bool(arrays["closed"])))
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


def _tamper(kind, path, other_entry):
    if kind == "empty":
        path.write_bytes(b"")
    elif kind == "truncated":
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif kind == "directory":
        path.unlink()
        path.mkdir()
        (path / "inside").write_text("x")
    elif kind == "foreign":
        shutil.copyfile(other_entry, path)
    else:
        a = _entry_arrays(path)
        if kind.startswith("wrenches_x2"):
            a["wrenches"] = a["wrenches"] * 2
        elif kind.startswith("truncated_rows"):
            for n in ("points", "directions", "wrenches", "faces", "corner_vertex"):
                a[n] = a[n][:-3]
        elif kind.startswith("nan"):
            a["points"] = a["points"].copy()
            a["points"][0, 0] = np.nan
        _rewrite(path, a, fix_checksum=kind.endswith("_resummed"))


DAMAGE = ["empty", "truncated", "directory", "foreign", "wrenches_x2", "truncated_rows", "nan",
          "wrenches_x2_resummed", "truncated_rows_resummed", "nan_resummed"]


@pytest.mark.parametrize("kind", DAMAGE)
def test_damaged_cache_entry_is_detected_rebuilt_and_reported_once(tmp_path, kind):
    cache = OwsCache(tmp_path)
    cache.from_mesh(box())
    cache.from_mesh(box((0.05, 0.03, 0.02)))  # another mesh: the source of a "foreign" entry
    key = ows_key(box().vertices, box().faces, None, "exact")
    entry = cache.path(key)
    other = next(p for p in (tmp_path / "ows").glob("*.npz") if p != entry)
    _tamper(kind, entry, other)
    fresh = ObjectWrenchSpace.from_mesh(box())
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        got = OwsCache(tmp_path).from_mesh(box())
        again = OwsCache(tmp_path).from_mesh(box())  # the rewritten entry: a clean hit
    reports = [w for w in seen if issubclass(w.category, CacheWarning)]
    assert len(reports) == 1 and str(entry) in str(reports[0].message), [str(w.message) for w in seen]
    for name in ARRAYS:
        assert np.array_equal(getattr(got, name), getattr(fresh, name)), name
        assert np.array_equal(getattr(again, name), getattr(fresh, name)), name
    assert entry.is_file()
    assert sorted(p.name for p in (tmp_path / "ows").iterdir()) == sorted([entry.name, other.name])  # no tmp


def test_failed_write_leaves_no_temporary_file(tmp_path, monkeypatch):
    cache = OwsCache(tmp_path)

    def broken(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez", broken)
    with pytest.warns(CacheWarning, match="cannot be written"):
        ows = cache.from_mesh(box())
    assert len(ows) > 0 and list((tmp_path / "ows").iterdir()) == []
    cache.from_mesh(box())  # no second warning, no write attempted
    assert cache.writable is False


# ------------------------------------------------------------------ processes, signals, locks
def _descendants(root):
    children = {}
    for name in os.listdir("/proc"):
        if name.isdigit():
            try:
                ppid = int(Path(f"/proc/{name}/stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(name))
    out, todo = set(), [root]
    while todo:
        for c in children.get(todo.pop(), []):
            out.add(c)
            todo.append(c)
    return out


def _alive(pids):
    alive = []
    for p in pids:
        try:
            state = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.append(p)
    return alive


def _rows_in(path):
    try:
        with sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=5) as conn:
            return conn.execute("SELECT COUNT(*) FROM rows").fetchone()[0]
    except sqlite3.Error:
        return 0


def _start_sweep(tmp_path, n=30, executor="local"):
    f = tmp_path / "big.toml"
    f.write_text(PLANAR.format(n=n))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "graspsim", "sweep", str(f), "--out", str(out), "--workers", "2",
           "--no-progress", "--no-cache", "--executor", executor]
    # output to files, not pipes: an orphan holding a pipe would hang the test instead of failing it
    proc = subprocess.Popen(cmd, stdout=(tmp_path / "stdout").open("w"), stderr=(tmp_path / "stderr").open("w"))
    deadline = time.monotonic() + 60
    while _rows_in(out / FILENAME) < 40 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert proc.poll() is None, (tmp_path / "stderr").read_text()
    kids = _descendants(proc.pid)
    assert len(kids) >= 3, kids  # the fork server, 2 workers (and the resource tracker)
    return f, out, cmd, proc, kids


def _wait_gone(pids, seconds=5.0):
    deadline = time.monotonic() + seconds
    while _alive(pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    return _alive(pids)


@POSIX
@pytest.mark.parametrize("executor", ["local", "ray"])
def test_sigkill_of_the_main_process_leaves_no_orphan(tmp_path, executor):
    if executor == "ray":
        pytest.importorskip("ray", reason="ray is not installed (pip install 'graspsim[ray]')")
    _, _, _, proc, kids = _start_sweep(tmp_path, executor=executor)
    os.kill(proc.pid, signal.SIGKILL)  # only the main process: its children must follow by themselves
    proc.wait(timeout=30)
    try:
        left = _wait_gone(kids, seconds=15.0)
        assert left == [], [_cmdline(p) for p in left]
    finally:
        for p in _alive(kids):
            os.kill(p, signal.SIGKILL)


def _cmdline(pid):
    """What a left-over process runs (for the failure message)."""
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")[:200]
    except OSError:
        return f"{pid} (gone)"


@POSIX
def test_sigterm_marks_the_run_interrupted_and_a_second_sweep_is_refused(tmp_path, capsys):
    f, out, cmd, proc, kids = _start_sweep(tmp_path)
    try:
        # a second sweep on the folder while the first holds it: refused, naming the folder and the holder
        assert main(["sweep", str(f), "--out", str(out), "--no-progress", "--workers", "1", "--no-cache"]) == 2
        err = capsys.readouterr().err
        assert f"--out {out} is in use by another graspsim sweep (pid {proc.pid} on " in err
        os.kill(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    stdout, stderr = (tmp_path / "stdout").read_text(), (tmp_path / "stderr").read_text()
    try:
        assert _wait_gone(kids) == []
    finally:
        for p in _alive(kids):
            os.kill(p, signal.SIGKILL)
    assert proc.returncode == 143, stderr
    assert "interrupted by SIGTERM" in stderr and "[interrupted]" in stdout
    with ResultStore.open(out, create=False) as st:
        runs, stored = st.runs(), st.finished_steps(st.scenarios()[0].hash)
    assert [r["status"] for r in runs] == ["interrupted"] and runs[0]["done"] == len(stored) > 0
    # the interrupted sweep let go of its folder: the next one takes it
    assert json_holder(out)["pid"] == proc.pid
    with SweepLock(out).acquire("next"):
        assert json_holder(out)["pid"] == os.getpid()


def json_holder(out):
    return SweepLock(out).holder()


def test_lock_of_a_dead_process_is_taken_over(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(PLANAR.format(n=2))
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCKNAME).write_text('{"pid": 999999, "host": "elsewhere", "started": "long ago"}\n')  # no flock
    assert main(["sweep", str(f), "--out", str(out), "--no-progress", "--workers", "1", "--no-cache"]) == 0
    assert json_holder(out)["pid"] == os.getpid()
    with SweepLock(out).acquire("test"):
        with pytest.raises(SweepLockedError, match=rf"pid {os.getpid()} on .*started"):
            run_sweeps([load_scenario(f)], out, progress=False)
    capsys.readouterr()


class Duplicating:
    """An executor that sends every outcome twice (as a retried task would)."""

    name, workers = "dup", 1

    def run(self, jobs, tasks, chunk=1):
        for o in make_executor("local", 1).run(jobs, tasks, chunk):
            yield o
            yield o


def test_discarded_rows_are_counted_and_summarised(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(PLANAR.format(n=2))
    s = run_sweeps([load_scenario(f)], tmp_path / "out", executor=Duplicating(), progress=False)
    assert (s.done, s.discarded) == (4, 4) and "4 discarded (already stored)" in s.format()
    assert main(["results", str(tmp_path / "out"), "--no-csv"]) == 0
    assert "4 row(s) discarded because their step was already stored" in capsys.readouterr().out


def test_results_csv_has_one_error_column(tmp_path):
    info = ScenarioInfo(hash="r" * 64, name="robotish", source=None, step_kind="robot", steps_total=3,
                        parameters=("g",), columns=("converged", "error", "measure"))
    with ResultStore.open(tmp_path / "out") as st:
        st.add_scenario(info)
        st.add(StepOutcome(info.hash, 0, {"g": 0.0}, {"converged": True, "error": "", "measure": 0.5}))
        st.add(StepOutcome(info.hash, 1, {"g": 1.0}, {"converged": False, "error": "unreachable: finger 1"}))
        st.add(StepOutcome(info.hash, 2, {"g": 2.0}, None, "RayMissError: finger 2 misses"))
        export_csv(st, tmp_path / "r.csv")
    with (tmp_path / "r.csv").open() as fh:
        header = next(csv.reader(fh))
        fh.seek(0)
        rows = list(csv.DictReader(fh))
    assert header.count("error") == 1 and header[-2:] == ["error", "step_ms"]
    assert [r["error"] for r in rows] == ["", "unreachable: finger 1", "RayMissError: finger 2 misses"]


def test_output_error_is_a_graspsim_error():
    with pytest.raises(OutputError):
        ResultStore.prepare_folder("/proc/graspsim-no-such-folder/x")


@POSIX
def test_sigterm_of_graspsim_run_marks_meta_interrupted(tmp_path):
    import json

    f = tmp_path / "s.toml"
    f.write_text(PLANAR.format(n=40))
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "graspsim", "run", str(f), "--out", str(out), "--no-progress",
                             "--no-rrd", "--no-plots"], stdout=(tmp_path / "o").open("w"),
                            stderr=(tmp_path / "e").open("w"))
    deadline = time.monotonic() + 60
    csv_path = out / "results.csv"
    while proc.poll() is None and time.monotonic() < deadline:
        if csv_path.is_file() and csv_path.read_text().count("\n") > 20:
            break
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGTERM)
    proc.wait(timeout=30)
    meta = json.loads((out / "meta.json").read_text())
    lines = csv_path.read_text().count("\n") - 1
    assert proc.returncode == 130 and meta["status"] == "interrupted", ((tmp_path / "e").read_text(), meta)
    assert 20 <= meta["steps_done"] == lines < 1600
