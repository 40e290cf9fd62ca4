"""The measure step scores each chain of steps with one grasp_quality_many call.

Rows equal single grasp_quality calls (1e-9), and as the chains are fixed by the step
indices, a sweep stores the same numbers with 1 or 2 workers, in one process
(`graspsim run`) and resumed from any subset of stored steps.
"""

import math

import pytest
import trimesh

import graspsim as g
from graspsim.parallel import make_executor, make_jobs, run_sweeps, scenario_hash
from graspsim.scenario import load_scenario
from graspsim.store import ResultStore
from graspsim.sweep import read_csv, run_sweep
from graspsim.sweep.chains import start_chain
from graspsim.sweep.measure_step import BATCH, MeasureStep

TIMING = {"measure_ms", "time_ms"}
STEPS = 2 * BATCH + 5  # three chains, the last one short

# four fingers on a cylinder (radius 30 mm, height 80 mm): two on the side, one on each cap; finger 1
# slides up the side along a straight edge of the mesh, and leaves the surface above the top
# (those steps fail, their chain's other steps do not); force closure comes and goes as it slides
SCENARIO = f"""
version = 1
name = "cylinder_batch"
[object]
mesh = "cylinder.stl"
[measure]
friction = 0.34
edges = 6
[[contacts]]
point = [0.03, 0.0, 0.0]
path = {{ parameter = "s", direction = [0.0, 0.0, 1.0] }}
[[contacts]]
point = [-0.03, 0.0, 0.0]
[[contacts]]
point = [0.0, 0.015, 0.04]
[[contacts]]
point = [0.0, -0.015, -0.04]
[sweep]
parameters = [{{ name = "s", start = -0.035, stop = 0.045, steps = {STEPS} }}]
"""


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    d = tmp_path_factory.mktemp("batch")
    # 400 sections: 1,600 faces, 4,800 OWS points (the box hierarchy's route)
    trimesh.creation.cylinder(radius=0.03, height=0.08, sections=400).export(d / "cylinder.stl")
    (d / "s.toml").write_text(SCENARIO)
    return load_scenario(d / "s.toml")


def rows_of(out, sc):
    with ResultStore.open(out, create=False) as st:
        rows = list(st.rows(scenario_hash(sc)))
    assert sorted(r.step for r in rows) == list(range(STEPS))
    return {r.step: ({k: v for k, v in r.result.items() if k not in TIMING} if r.result is not None
                     else r.error) for r in rows}


def test_chain_rows_equal_single_calls_and_one_batch_per_chain(scenario, monkeypatch):
    calls = []
    many = g.grasp_quality_many

    def counted(ows, grasps, *a, **k):
        calls.append(len(grasps))
        return many(ows, grasps, *a, **k)

    monkeypatch.setattr(g, "grasp_quality_many", counted)
    step = MeasureStep(scenario)
    assert step.chain_length == BATCH
    kinds, failed = set(), 0
    m = scenario.measure
    for k in range(STEPS):
        if k % BATCH == 0:
            start_chain(step, scenario.sweep, k)
        p = scenario.sweep.point(k)
        try:
            row = step(p)
        except g.errors.ScenarioError as exc:
            assert "off the object's surface" in str(exc)
            failed += 1
            continue
        q = g.grasp_quality(step.ows, step.contacts(p), m.edges, negative=m.negative, surface_tol=math.inf)
        assert row["force_closure"] == q.force_closure
        assert abs(row["measure"] - q.value) <= 1e-9 * abs(q.value), (k, row["measure"], q.value)
        kinds.add(q.force_closure)
    assert kinds == {True, False} and 0 < failed < BATCH
    assert len(calls) == 3 and sum(calls) == STEPS - failed  # one batch per chain, the failing steps left out


def test_workers_one_process_and_resume_store_the_same_numbers(scenario, tmp_path):
    one = run_sweeps([scenario], tmp_path / "one", executor=make_executor("local", 1), progress=False)
    two = run_sweeps([scenario], tmp_path / "two", executor=make_executor("local", 2), progress=False)
    assert one.done == two.done == STEPS
    ref = rows_of(tmp_path / "one", scenario)
    assert rows_of(tmp_path / "two", scenario) == ref  # bit for bit
    # resumed with a few steps of every chain already stored: each chain is scored whole again
    out = tmp_path / "partial"
    (job,) = make_jobs([scenario])
    keep = {1, 2, BATCH + 7, 2 * BATCH}
    with ResultStore.open(out) as st:
        st.add_scenario(job.info)
        with ResultStore.open(tmp_path / "one", create=False) as src:
            for r in src.rows():
                if r.step in keep:
                    st.add(r)
    again = run_sweeps([scenario], out, executor=make_executor("local", 2), progress=False)
    assert (again.done, again.skipped) == (STEPS - len(keep), len(keep))
    assert rows_of(out, scenario) == ref
    # graspsim run (one process, no store) follows the same chains; it stops at the first failing step
    with pytest.raises(g.errors.ScenarioError, match="off the object's surface"):
        run_sweep(scenario, tmp_path / "run", progress=False, plots=False)
    cols = read_csv(tmp_path / "run" / "results.csv")
    first_failed = min(k for k in range(STEPS) if not isinstance(ref[k], dict))
    assert len(cols["measure"]) == first_failed > BATCH
    for k in range(first_failed):
        assert cols["measure"][k] == ref[k]["measure"] and cols["inscribed_ball"][k] == ref[k]["inscribed_ball"]


def test_a_failing_batch_leaves_every_step_to_its_own_call(scenario, monkeypatch):
    def broken(*a, **k):
        raise RuntimeError("a bug in the batch")

    ref = MeasureStep(scenario)
    monkeypatch.setattr(g, "grasp_quality_many", broken)
    step = MeasureStep(scenario)
    start_chain(step, scenario.sweep, 0)
    for k in range(BATCH):
        p = scenario.sweep.point(k)
        a, b = step(p), ref(p)  # ref: no chain scored, single calls
        assert {c: v for c, v in a.items() if c not in TIMING} == {c: v for c, v in b.items() if c not in TIMING}


def test_the_baseline_column_can_be_left_out(scenario, tmp_path):
    import dataclasses

    off = dataclasses.replace(scenario, measure=dataclasses.replace(scenario.measure, inscribed_ball=False))
    a, b = MeasureStep(scenario), MeasureStep(off)
    assert "inscribed_ball" in a.columns and "inscribed_ball" not in b.columns
    assert [c for c in a.columns if c != "inscribed_ball"] == list(b.columns)
    start_chain(a, scenario.sweep, 0)
    start_chain(b, off.sweep, 0)
    for k in range(4):
        ra, rb = a(scenario.sweep.point(k)), b(off.sweep.point(k))
        assert "inscribed_ball" not in rb and ra["inscribed_ball"] >= 0
        assert {c: v for c, v in ra.items() if c not in TIMING | {"inscribed_ball"}} == \
            {c: v for c, v in rb.items() if c not in TIMING}


def test_inscribed_ball_key_is_read_and_checked(tmp_path):
    from graspsim.scenario import parse_scenario

    base = {"version": 1, "object": {"shape": "rectangle", "params": {"width": 0.1, "height": 0.05}},
            "contacts": [{"point": [0.0, 0.025]}, {"point": [0.0, -0.025]}]}
    assert parse_scenario({**base, "measure": {"inscribed_ball": False}}).measure.inscribed_ball is False
    assert parse_scenario(base).measure.inscribed_ball is True
    with pytest.raises(g.errors.ScenarioError, match="inscribed_ball.*true or false"):
        parse_scenario({**base, "measure": {"inscribed_ball": "no"}})
