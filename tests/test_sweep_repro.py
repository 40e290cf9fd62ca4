"""Reproducible sweeps with the IK warm start on: the numbers depend on the scenario only.

A robot sweep run by `graspsim run` (one process), by `graspsim sweep` with 1 worker, with 2 workers,
and killed three times (SIGKILL, in the middle of warm-start chains) and resumed, must store the same
numbers (1e-12 relative; in practice bit for bit). Plus: lazy parameter points (a 1e9-step sweep).
"""

import math
import os
import sqlite3
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
import trimesh

from graspsim.parallel import make_executor, make_jobs, run_sweeps, scenario_hash
from graspsim.parallel.work import pending_tasks
from graspsim.scenario import load_scenario, parse_scenario
from graspsim.store import FILENAME, ResultStore
from graspsim.sweep import read_csv, run_sweep
from graspsim.sweep.measure_step import BATCH

TESTS = Path(__file__).parent
TIMING = {"ik_ms", "measure_ms", "time_ms"}
STEPS, CHAIN = 30, 4  # 8 chains, the last of 2 steps

# Fig. 15 geometry (docs/robot.md): the palm approaches a box along world +x; the gap is swept.
SCENARIO = f"""
version = 1
name = "box_gap_chains"
[object]
mesh = "box.stl"
[robot]
object_position = [0.75, 0.0, 0.55]
warm_start_chain = {CHAIN}
ik = {{ max_iters = 60 }}
[palm]
position = [0.72, 0.0, 0.55]
approach = [1.0, 0.0, 0.0]
up = [0.0, 0.0, 1.0]
path = {{ parameter = "gap", direction = [-1.0, 0.0, 0.0] }}
[[contacts]]
point = [0.0, 0.0, 0.03]
[[contacts]]
point = [0.0, -0.025, -0.03]
[[contacts]]
point = [0.0, 0.025, -0.03]
[sweep]
parameters = [{{ name = "gap", start = 0.06, stop = 0.10, steps = {STEPS} }}]
"""


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("repro")
    trimesh.creation.box(extents=(0.06, 0.08, 0.06)).export(d / "box.stl")
    (d / "s.toml").write_text(SCENARIO)
    return d / "s.toml"


def stored(out, sc):
    with ResultStore.open(out, create=False) as st:
        rows = list(st.rows(scenario_hash(sc)))
    assert sorted(r.step for r in rows) == list(range(STEPS))  # every step once
    return {r.step: {k: v for k, v in r.result.items() if k not in TIMING} for r in rows}


def assert_same(a, b, what):
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].keys() == b[k].keys(), (what, k)
        for c, x in a[k].items():
            y = b[k][c]
            if isinstance(x, float) and isinstance(y, float):
                same = (math.isnan(x) and math.isnan(y)) or abs(x - y) <= 1e-12 * max(abs(x), abs(y))
                assert same, f"{what}: step {k} column {c}: {x!r} != {y!r}"
            else:
                assert x == y, f"{what}: step {k} column {c}: {x!r} != {y!r}"


def _rows_in(path):
    try:
        with sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=5) as conn:
            return conn.execute("SELECT COUNT(*) FROM rows").fetchone()[0]
    except sqlite3.Error:
        return 0


def killed_and_resumed(f, out):
    """Sweep with the slowed robot step in a subprocess, SIGKILLed three times mid-chain, then finished."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])}
    code = "import sys, sweep_slow_step; from graspsim.cli import main; sys.exit(main(sys.argv[1:]))"
    kills = []
    for workers, more in [(1, 5), (2, 6), (1, 5), (2, None)]:
        cmd = [sys.executable, "-c", code, "sweep", str(f), "--out", str(out), "--workers", str(workers),
               "--no-progress", "--no-cache"]
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        if more is None:
            stdout, stderr = proc.communicate(timeout=120)
            assert proc.returncode == 0, stderr.decode()
            return kills, stdout.decode()
        target = _rows_in(out / FILENAME) + more  # kill once this run has stored a few rows of its own
        deadline = time.monotonic() + 60
        while _rows_in(out / FILENAME) < target and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
        proc.kill()
        proc.communicate()
        kills.append(_rows_in(out / FILENAME))
    raise AssertionError("unreachable")


def test_numbers_do_not_depend_on_workers_chunking_or_kills(scenario_file, tmp_path):
    sc = load_scenario(scenario_file)
    one = run_sweeps([sc], tmp_path / "one", executor=make_executor("local", 1), progress=False)
    two = run_sweeps([sc], tmp_path / "two", executor=make_executor("local", 2), progress=False)
    assert one.done == two.done == STEPS
    ref = stored(tmp_path / "one", sc)
    assert all(r["converged"] for r in ref.values())
    # the warm start is on: each chain's first step starts cold from the home pose and needs more iterations
    its = [ref[k]["iterations"] for k in range(STEPS)]
    assert min(its[::CHAIN]) > max(i for k, i in enumerate(its) if k % CHAIN)
    assert_same(stored(tmp_path / "two", sc), ref, "2 workers vs 1")

    kills, last = killed_and_resumed(scenario_file, tmp_path / "killed")
    assert kills == sorted(kills) and 0 < kills[0] < kills[1] < kills[2] < STEPS, kills
    assert "skipped (already stored)" in last
    assert_same(stored(tmp_path / "killed", sc), ref, f"killed at {kills} rows and resumed vs 1 worker")
    with ResultStore.open(tmp_path / "killed", create=False) as st:
        statuses = [r["status"] for r in st.runs()]
    assert statuses == ["killed", "killed", "killed", "complete"]

    # graspsim run (one process, no store) follows the same chains
    res = run_sweep(sc, tmp_path / "run", progress=False, plots=False)
    cols = read_csv(res.csv)
    for k in range(STEPS):
        for c in ("F_1", "F_2", "F_3", "measure", "residual_1", "q_a1", "iterations"):
            assert cols[c][k] == pytest.approx(ref[k][c], rel=1e-12, abs=0), (k, c)


def test_resume_in_the_middle_of_a_chain_recomputes_it_from_its_start(scenario_file, tmp_path):
    sc = load_scenario(scenario_file)
    run_sweeps([sc], tmp_path / "ref", progress=False)
    ref = stored(tmp_path / "ref", sc)
    out = tmp_path / "partial"
    (job,) = make_jobs([sc])
    # store steps 0-1 and 5 only (as after kills mid-chain), then resume with 2 workers
    with ResultStore.open(out) as st:
        st.add_scenario(job.info)
        with ResultStore.open(tmp_path / "ref", create=False) as src:
            for r in src.rows():
                if r.step in (0, 1, 5):
                    st.add(r)
    with ResultStore.open(out, create=False) as st:
        finished = {job.hash: st.finished_steps(job.hash)}
    tasks = list(pending_tasks([job], finished))
    assert (tasks[0].start, tasks[0].stop, tasks[0].emit) == (0, 4, (2, 3))  # from the chain's start
    assert (tasks[1].start, tasks[1].stop, tasks[1].emit) == (4, 8, (4, 6, 7))
    s = run_sweeps([sc], out, executor=make_executor("local", 2), progress=False)
    assert (s.done, s.skipped, s.discarded) == (STEPS - 3, 3, 0)
    assert_same(stored(out, sc), ref, "resumed mid-chain vs uninterrupted")


def test_a_billion_steps_are_generated_lazily(tmp_path):
    f = tmp_path / "huge.toml"
    f.write_text("""
version = 1
[object]
shape = "rectangle"
params = { width = 0.1, height = 0.05 }
[[contacts]]
point = [0.0, 0.025]
path = { parameter = "s", direction = [1, 0] }
[[contacts]]
point = [0.0, -0.025]
[sweep]
parameters = [{ name = "s", start = -0.01, stop = 0.01, steps = 1000000000 }]
""")
    tracemalloc.start()
    try:
        sc = load_scenario(f)
        (job,) = make_jobs([sc])
        first = next(pending_tasks([job], {}))
        last = sc.sweep.point(999_999_999)
        mid = sc.sweep.point(123_456_789)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert len(sc.sweep) == job.info.steps_total == 1_000_000_000
    assert peak < 20e6, peak  # a few MB of imports and objects, not 8 GB of points
    assert last == {"s": 0.01} and (first.start, first.stop) == (0, BATCH)  # a chain of measure steps
    step = 0.02 / 999_999_999
    assert mid["s"] == 123_456_789 * step + -0.01  # numpy.linspace's formula, value for value
    it = sc.sweep.points()
    assert [next(it), next(it)] == [{"s": -0.01}, {"s": step - 0.01}]  # iterating is lazy too
    small = parse_scenario({"version": 1, "object": {"shape": "rectangle", "params": {"width": 0.1, "height": 0.05}},
                            "contacts": [{"point": [0.0, 0.025], "path": {"parameter": "s", "direction": [1, 0]}}],
                            "sweep": {"parameters": [{"name": "s", "start": -0.01, "stop": 0.013, "steps": 47}]}})
    assert [p["s"] for p in small.sweep.points()] == np.linspace(-0.01, 0.013, 47).tolist()


def test_ray_executor_gives_the_same_numbers(scenario_file, tmp_path):
    ray = pytest.importorskip("ray", reason="ray is not installed (pip install 'graspsim[ray]')")
    sc = load_scenario(scenario_file)
    run_sweeps([sc], tmp_path / "one", executor=make_executor("local", 1), progress=False)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        s = run_sweeps([sc], tmp_path / "ray", executor=make_executor("ray", 2), progress=False)
    finally:
        ray.shutdown()
    assert (s.done, s.executor) == (STEPS, "ray")
    assert_same(stored(tmp_path / "ray", sc), stored(tmp_path / "one", sc), "ray, 2 workers vs local, 1")


@pytest.mark.parametrize("value, message", [(0, "must be >= 1"), (True, "must be an integer"),
                                            (2.5, "must be an integer")])
def test_warm_start_chain_is_checked(scenario_file, value, message):
    from graspsim.errors import ScenarioError

    text = scenario_file.read_text().replace(f"warm_start_chain = {CHAIN}",
                                             f"warm_start_chain = {str(value).lower()}")
    bad = scenario_file.with_name("bad.toml")
    bad.write_text(text)
    with pytest.raises(ScenarioError, match=rf"warm_start_chain: {message}"):
        load_scenario(bad)
