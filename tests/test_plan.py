"""graspsim plan: reproducible for a seed, the best grasp re-scored by `graspsim run`, infeasible never best."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from graspsim.cli import main
from graspsim.errors import InvalidInputError, OutputError, ScenarioError
from graspsim.plan import INFEASIBLE, Evaluator, plan_grasp, read_space_file
from graspsim.plan.evaluate import grasp_table, palm_table
from graspsim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
DOLPHIN = ROOT / "scenarios" / "paper3d_dolphin.toml"
LION = ROOT / "scenarios" / "paper3d_lion.toml"


@pytest.fixture(scope="module")
def dolphin_plans(tmp_path_factory):
    """Two plans of the same seed (one and two workers) and one of another seed, 60 evaluations:
    the 41 sweep steps, then CMA-ES."""
    base = tmp_path_factory.mktemp("plan")
    a = plan_grasp(DOLPHIN, base / "a", evaluations=60, seed=3, top=3)
    b = plan_grasp(DOLPHIN, base / "b", evaluations=60, seed=3, workers=2, top=3)
    c = plan_grasp(DOLPHIN, base / "c", evaluations=60, seed=4, top=3)
    return base, a, b, c


def test_same_seed_same_plan(dolphin_plans):
    base, a, b, c = dolphin_plans
    rows_a = (base / "a" / "plan.csv").read_text().splitlines()
    rows_b = (base / "b" / "plan.csv").read_text().splitlines()
    rows_c = (base / "c" / "plan.csv").read_text().splitlines()
    assert len(rows_a) == 61
    assert rows_a == rows_b  # same seed, one or two workers: the same candidates, byte for byte
    assert rows_a[:42] == rows_c[:42]  # the sweep seeds do not depend on the seed ...
    assert rows_a[42:] != rows_c[42:]  # ... the CMA-ES candidates do
    assert a.best_measure == b.best_measure
    summary = json.loads((base / "a" / "plan.json").read_text())
    assert summary["evaluations"] == 60 and summary["seed"] == 3
    assert summary["best_measure"] == a.best_measure
    assert summary["best_scenario"] == "grasp_1.toml"
    assert (base / "a" / "plan.png").stat().st_size > 0


def test_prefix_of_a_longer_plan(dolphin_plans, tmp_path):
    """A plan stopped after N evaluations is the first N candidates of a longer one (so a
    wall-clock budget that allowed N is reproduced by --evaluations N)."""
    base, a, _, _ = dolphin_plans
    short = plan_grasp(DOLPHIN, tmp_path / "s", evaluations=47, seed=3)
    assert (tmp_path / "s" / "plan.csv").read_text().splitlines() == \
        (base / "a" / "plan.csv").read_text().splitlines()[:48]
    assert short.evaluations == 47


def test_best_rescored_by_graspsim_run(dolphin_plans, tmp_path):
    base, a, _, _ = dolphin_plans
    assert a.best is not None and a.best["feasible"]
    feasible = [c["measure"] for c in a.candidates if c["feasible"]]
    assert a.best_measure == max(feasible)
    for rank, cand in enumerate(a.top[:2], start=1):
        out = tmp_path / f"run{rank}"
        assert main(["run", str(base / "a" / f"grasp_{rank}.toml"), "--out", str(out), "--no-rrd", "--no-plots",
                     "--no-progress"]) == 0
        rows = list(csv.DictReader((out / "results.csv").open()))
        assert len(rows) == 1
        assert abs(float(rows[0]["measure"]) - cand["measure"]) <= 1e-9
        assert rows[0]["converged"] == "1" and rows[0]["touch_ok"] == "1"
        assert float(rows[0]["penetration"]) <= 5e-4
    assert a.top[0] is a.best
    assert [t["measure"] for t in a.top] == sorted((t["measure"] for t in a.top), reverse=True)


def test_infeasible_never_best(tmp_path):
    """On the lion's sweep the largest M is a grasp whose tips cannot touch their targets:
    the plan must not report it (nor any other infeasible candidate) as best."""
    res = plan_grasp(LION, tmp_path / "lion", evaluations=50, seed=0)
    infeasible = [c for c in res.candidates if not c["feasible"]]
    assert infeasible and all(c["score"] < INFEASIBLE for c in infeasible)
    measured = [c for c in infeasible if c.get("measure") is not None]
    assert measured, "the case must hold infeasible candidates with a measure"
    top_infeasible = max(c["measure"] for c in measured)
    feasible = [c for c in res.candidates if c["feasible"]]
    if res.best is None:
        assert not feasible
    else:
        assert res.best["feasible"] and res.best_measure == max(c["measure"] for c in feasible)
        assert all(t["feasible"] for t in res.top)
    assert top_infeasible > max([c["measure"] for c in feasible], default=-np.inf)
    summary = json.loads((tmp_path / "lion" / "plan.json").read_text())
    assert summary["best_measure"] != top_infeasible


def test_unreachable_and_penetrating_are_infeasible():
    ev = Evaluator(load_scenario(DOLPHIN))
    R = np.array(ev.step.palm.rotation, float)
    grasp = grasp_table("pinch", {"depth": 0.085, "offsets": [0.0, 0.02, -0.02]})
    base = np.array(ev.step.palm.position, float)
    ok = ev(palm_table(R, base), grasp)
    assert ok["feasible"], ok["why"]
    far = ev(palm_table(R, base + [0.0, 0.0, 0.6]), grasp_table("pinch", {"depth": 0.685,
                                                                            "offsets": [0.0, 0.02, -0.02]}))
    assert not far["feasible"] and "unreachable" in far["why"] and far["score"] < INFEASIBLE
    deep = ev(palm_table(R, base - [0.0, 0.0, 0.06]), grasp_table("pinch", {"depth": 0.025,
                                                                             "offsets": [0.0, 0.02, -0.02]}))
    assert not deep["feasible"] and deep["score"] < INFEASIBLE, deep
    # the same candidate scores the same whatever was evaluated before it (cold IK)
    again = ev(palm_table(R, base), grasp)
    assert again["measure"] == ok["measure"]


def test_bad_input(tmp_path):
    (tmp_path / "space.toml").write_text("[bounds]\nlevel_1 = [0.1]\n")
    with pytest.raises(ScenarioError, match="low, high"):
        read_space_file(tmp_path / "space.toml")
    with pytest.raises(ScenarioError, match="unknown dimension"):
        plan_grasp(DOLPHIN, evaluations=1, bounds={"nope": (0, 1)})
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x.txt").write_text("x")
    with pytest.raises(OutputError):
        plan_grasp(DOLPHIN, tmp_path / "full", evaluations=1, force=True)
    assert main(["plan", str(ROOT / "scenarios" / "planar_c.toml"), "--out", str(tmp_path / "p"),
                 "--evaluations", "1", "--no-progress"]) == 2
    with pytest.raises(ScenarioError, match=r"needs a \[grasp\]"):  # explicit [[contacts]]: nothing to search
        plan_grasp(ROOT / "scenarios" / "fig15_finger_config.toml", evaluations=1)


def test_robust_objective_is_the_worst_m(tmp_path):
    """The robust score is never above M, equals M for a vanishing radius, and equals the
    smallest M of the moved grasps computed one by one."""
    from graspsim import grasp_quality
    from graspsim.plan.robust import moved_grasps, robust_measure

    ev = Evaluator(load_scenario(DOLPHIN), robust=2e-3)
    R = np.array(ev.step.palm.rotation, float)
    row = ev(palm_table(R, np.array(ev.step.palm.position, float)),
             grasp_table("pinch", {"depth": 0.085, "offsets": [0.0, 0.02, -0.02]}))
    assert row["feasible"] and row["robust_measure"] == row["score"] < row["measure"]
    contacts = ev.step.last_state()["contacts"]
    grasps = moved_grasps(ev.step.ows, contacts, 2e-3)
    assert len(grasps) == 12
    for g in grasps:  # one contact moved, by about the radius, still on the surface
        moved = [np.linalg.norm(a.point - b.point) for a, b in zip(g, contacts)]
        assert sum(d > 0 for d in moved) == 1 and max(moved) < 2.5e-3
    plain = min(grasp_quality(ev.step.ows, g, 8, surface_tol=float("inf")).value for g in grasps)
    assert abs(row["robust_measure"] - min(plain, row["measure"])) <= 1e-9
    tiny = robust_measure(ev.step.ows, contacts, 1e-9, nominal=row["measure"])
    assert abs(tiny - row["measure"]) <= 1e-6 * max(1.0, abs(row["measure"]))
    res = plan_grasp(DOLPHIN, tmp_path / "r", evaluations=45, seed=0, robust=2e-3, record=False)
    feas = [c for c in res.candidates if c["feasible"]]
    assert feas and all(c["robust_measure"] <= c["measure"] for c in feas)
    assert res.best["robust_measure"] == max(c["robust_measure"] for c in feas)


def test_space_file_bounds_and_fixed(tmp_path):
    (tmp_path / "space.toml").write_text('fixed = ["rot_z"]\n[bounds]\ndistance = [0.09, 0.11]\n')
    bounds, fixed = read_space_file(tmp_path / "space.toml")
    res = plan_grasp(DOLPHIN, evaluations=30, seed=1, bounds=bounds, fixed=fixed, seed_sweep=False)
    assert "rot_z" not in res.space.names and "distance" in res.space.names
    start = res.space.fixed["rot_z"]
    for c in res.candidates:
        assert c["values"]["rot_z"] == start
        assert 0.09 <= c["values"]["distance"] <= 0.11
    assert all(c["source"] == "cma" for c in res.candidates)


def test_torque_bound_objectives():
    """cap: the score is min(M, the torque bound at the fatal spot); require: a feasible grasp's
    bound is at least 0.95 M, and the candidates cut by it are flagged."""
    from graspsim.plan.evaluate import TORQUE_REQUIRE

    cap = plan_grasp(DOLPHIN, evaluations=50, seed=2, torque_bound="cap", record=False)
    fc = [c for c in cap.candidates if c["feasible"] and c.get("force_closure")]
    assert fc and all(c["score"] == min(c["measure"], c["torque_bound"]) for c in fc)
    assert any(c["torque_bound"] < c["measure"] for c in fc)  # the bound does bind somewhere
    req = plan_grasp(DOLPHIN, evaluations=50, seed=2, torque_bound="require", record=False)
    for c in req.candidates:
        if c["feasible"] and c.get("force_closure"):
            assert c["torque_bound"] >= TORQUE_REQUIRE * c["measure"]
        if "torque bound binds" in c["why"]:
            assert not c["feasible"] and c["torque_bound"] < TORQUE_REQUIRE * c["measure"]
    # the same candidates up to the first generation's scores: the sweep seeds agree, flags aside
    assert [c["measure"] for c in req.candidates[:41]] == [c["measure"] for c in cap.candidates[:41]]
    with pytest.raises(InvalidInputError):
        plan_grasp(DOLPHIN, evaluations=1, torque_bound="maybe")
