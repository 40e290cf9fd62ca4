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
    a = plan_grasp(DOLPHIN, base / "a", evaluations=60, seed=3, confirm=0, top=3)
    b = plan_grasp(DOLPHIN, base / "b", evaluations=60, seed=3, confirm=0, workers=2, top=3)
    c = plan_grasp(DOLPHIN, base / "c", evaluations=60, seed=4, confirm=0, top=3)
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
    short = plan_grasp(DOLPHIN, tmp_path / "s", evaluations=47, seed=3, confirm=0)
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
    """On the lion's sweep the largest M is a grasp whose tips cannot touch their targets: with
    ``touch="target"`` the plan must not report it (nor any other infeasible candidate) as best."""
    res = plan_grasp(LION, tmp_path / "lion", evaluations=50, seed=0, confirm=0, touch="target")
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
    res = plan_grasp(DOLPHIN, tmp_path / "r", evaluations=45, seed=0, confirm=0, robust=2e-3, record=False)
    feas = [c for c in res.candidates if c["feasible"]]
    assert feas and all(c["robust_measure"] <= c["measure"] for c in feas)
    assert res.best["robust_measure"] == max(c["robust_measure"] for c in feas)


def test_space_file_bounds_and_fixed(tmp_path):
    (tmp_path / "space.toml").write_text('fixed = ["rot_z"]\n[bounds]\ndistance = [0.09, 0.11]\n')
    bounds, fixed = read_space_file(tmp_path / "space.toml")
    res = plan_grasp(DOLPHIN, evaluations=30, seed=1, confirm=0, bounds=bounds, fixed=fixed, seed_sweep=False)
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

    cap = plan_grasp(DOLPHIN, evaluations=50, seed=2, confirm=0, torque_bound="cap", record=False)
    fc = [c for c in cap.candidates if c["feasible"] and c.get("force_closure")]
    assert fc and all(c["score"] == min(c["measure"], c["torque_bound"]) for c in fc)
    assert any(c["torque_bound"] < c["measure"] for c in fc)  # the bound does bind somewhere
    req = plan_grasp(DOLPHIN, evaluations=50, seed=2, confirm=0, torque_bound="require", record=False)
    for c in req.candidates:
        if c["feasible"] and c.get("force_closure"):
            assert c["torque_bound"] >= TORQUE_REQUIRE * c["measure"]
        if "torque bound binds" in c["why"]:
            assert not c["feasible"] and c["torque_bound"] < TORQUE_REQUIRE * c["measure"]
    # the same candidates up to the first generation's scores: the sweep seeds agree, flags aside
    assert [c["measure"] for c in req.candidates[:41]] == [c["measure"] for c in cap.candidates[:41]]
    with pytest.raises(InvalidInputError):
        plan_grasp(DOLPHIN, evaluations=1, torque_bound="maybe")


# ---------------------------------------------------------------- confirmation in physics
def _timeless(checks):
    return [{k: v for k, v in c.items() if k not in ("cpu_s", "wall_s")} for c in checks]


def test_decided_search_gives_the_full_answer():
    """breaking_push(decide=d) answers "ratio >= d" exactly as the full search does, with no more
    probes (servo point fingers on the box of tests/grasps.py)."""
    from grasps import physics_box, physics_contacts

    from graspsim import ObjectWrenchSpace, grasp_quality
    from graspsim.physics import SimSettings, breaking_push, point_finger_scene, settle

    s = SimSettings(controller="servo", kp=2000.0, kv=20.0, density=200.0)
    box, cs = physics_box(), physics_contacts(0.5)
    q = grasp_quality(ObjectWrenchSpace.from_mesh(box), cs, edges=64)
    sim = point_finger_scene(box, cs, s)
    st = settle(sim, s)
    full = breaking_push(sim, st, q.fatal.point, q.fatal.force, q.value, s, tol=0.05)
    assert 0.5 < full.ratio < 1.5
    for d in (0.3, 0.9, 0.95, full.ratio - 0.03, full.ratio + 0.03, 1.05, 1.2, 2.0):
        part = breaking_push(sim, st, q.fatal.point, q.fatal.force, q.value, s, tol=0.05, decide=d)
        assert (part.ratio >= d) == (full.ratio >= d), (d, part.probes, full.probes)
        assert len(part.probes) <= len(full.probes)
        assert all(dict(full.probes)[k].held == o.held for k, o in part.probes)  # same verdicts
    if full.held_09:  # 0.9 held settles "at least 0.3": one probe
        assert len(breaking_push(sim, st, q.fatal.point, q.fatal.force, q.value, s, decide=0.3).probes) == 1


@pytest.fixture(scope="module")
def confirmed_plans(tmp_path_factory):
    base = tmp_path_factory.mktemp("confirm")
    a = plan_grasp(DOLPHIN, base / "a", evaluations=60, seed=3, top=3, confirm=3, record=False)
    b = plan_grasp(DOLPHIN, base / "b", evaluations=60, seed=3, top=3, confirm=3, record=False)
    return base, a, b


def test_confirmed_best_holds_in_validate(confirmed_plans):
    """The confirmed best grasp holds 0.9 M in `graspsim validate` (the full check) and the
    confirmation's answer is validate's; the same seed gives the same plan and confirmations."""
    base, a, b = confirmed_plans
    assert a.confirmations and a.best is not None and a.best["confirmed"] is True
    summary = json.loads((base / "a" / "plan.json").read_text())
    conf = summary["confirmation"]
    assert summary["best_scenario"] == "grasp_1.toml" and summary["best_eval"] == a.best["eval"]
    assert conf["checked"] == len(a.confirmations) and conf["stop"] == "held" and conf["held_eval"] == a.best["eval"]
    assert all(not c["holds"] for c in conf["checks"][:-1]) and conf["checks"][-1]["holds"]
    out = base / "val"
    assert main(["validate", str(base / "a" / "grasp_1.toml"), "--out", str(out), "--no-rrd"]) == 0
    row = next(csv.DictReader((out / "validate.csv").open()))
    assert float(row["breaking_push"]) >= 0.9 * float(row["measure"])
    assert abs(float(row["measure"]) - conf["checks"][-1]["measure_32"]) <= 1e-12
    # reproducible: the same candidates, the same confirmations, byte-identical plan.csv
    assert (base / "a" / "plan.csv").read_text() == (base / "b" / "plan.csv").read_text()
    assert _timeless(a.confirmations) == _timeless(b.confirmations)
    header = (base / "a" / "plan.csv").read_text().splitlines()[0].split(",")
    assert "confirmed" in header


def test_failed_confirmation_is_never_best(tmp_path, monkeypatch):
    """With the first two distinct grasps failing their check (a stand-in for the physics), the
    best is the third, written as grasp_1.toml; the failures are recorded, in score order."""
    import graspsim.plan.confirm as confirm_mod

    calls = []

    def fake(evaluator, cand, share=0.9, settings=None):
        calls.append(cand["eval"])
        return {"eval": cand["eval"], "measure": cand["measure"], "holds": len(calls) > 2, "cpu_s": 0.0,
                "wall_s": 0.0}

    monkeypatch.setattr(confirm_mod, "confirm", fake)
    res = plan_grasp(DOLPHIN, tmp_path / "p", evaluations=60, seed=3, top=3, confirm=5, record=False)
    ranked = sorted((c for c in res.candidates if c["feasible"] and c.get("force_closure")),
                    key=lambda c: (-c["score"], c["eval"]))
    looked = [c["eval"] for c in res.confirmations]  # simulated or skipped, in order
    assert looked[0] == ranked[0]["eval"] and res.best_unconfirmed is ranked[0]
    assert len(calls) == 3 and [e for e, c in zip(looked, res.confirmations) if "skipped" not in c] == calls
    scores = [res.candidates[e]["score"] for e in looked]
    assert scores == sorted(scores, reverse=True)
    for c in res.confirmations:  # skipped: the joint torques cannot deliver 0.9 M at the fatal spot
        assert ("skipped" in c) == (c.get("torque_bound", np.inf) < 0.9 * c["measure"])
    assert res.best["eval"] == calls[2] and res.best["confirmed"] is True
    assert all(res.candidates[e]["confirmed"] is False for e in calls[:2])
    summary = json.loads((tmp_path / "p" / "plan.json").read_text())
    assert summary["best_eval"] == calls[2] and summary["top"][0]["eval"] == calls[2]
    assert summary["top"][0]["confirmed"] is True
    assert f"evaluation {calls[2]} " in (tmp_path / "p" / "grasp_1.toml").read_text()
    rows = {int(r["eval"]): r for r in csv.DictReader((tmp_path / "p" / "plan.csv").open())}
    assert [rows[e]["confirmed"] for e in calls] == ["0", "0", "1"]
    # none holds: no best, no best scenario, exit status 1
    calls.clear()
    monkeypatch.setattr(confirm_mod, "confirm", lambda ev, c, share=0.9, settings=None: {
        "eval": c["eval"], "measure": c["measure"], "holds": False, "cpu_s": 0.0, "wall_s": 0.0})
    assert main(["plan", str(DOLPHIN), "--out", str(tmp_path / "n"), "--evaluations", "45", "--confirm", "2",
                 "--no-rrd", "--no-progress"]) == 1
    summary = json.loads((tmp_path / "n" / "plan.json").read_text())
    assert summary["best_scenario"] is None and summary["best_measure"] is None
    assert summary["confirmation"]["checked"] == 2 and summary["confirmation"]["stop"] == "count"
    with pytest.raises(InvalidInputError):
        plan_grasp(DOLPHIN, evaluations=1, confirm=-1)


def test_push_damping_settings():
    """The fingers' damper during the pushes (graspsim.physics.settings.SimSettings.push_damping):
    by default the settle's rotational part only, so the hold time is the undamped one."""
    from graspsim.physics.search import resolving_hold
    from graspsim.physics.settings import SimSettings

    s = SimSettings()
    assert s.during_push() == (0.0, s.object_damping[1])
    assert SimSettings(damp_push=True).during_push() == tuple(s.object_damping)
    assert s.with_(push_damping=(0.0, 0.0)).during_push() == (0.0, 0.0)
    assert resolving_hold(0.1, 0.2, s) == resolving_hold(0.1, 0.2, s.with_(push_damping=(0.0, 0.0)))
    assert resolving_hold(0.1, 0.2, s.with_(push_damping=(5.0, 0.0))) > resolving_hold(0.1, 0.2, s)
    for bad in ((1.0,), (0.0, -1.0), "x"):
        with pytest.raises(InvalidInputError, match="push_damping"):
            SimSettings(push_damping=bad)


def test_budget_is_the_whole_command():
    """--budget covers the start-up and the outputs: the planner gets what is left, and a budget the
    start-up already used up is refused with what it took."""
    from graspsim.commands.plan import OUTPUT_RESERVE_S, planner_budget, since_start

    started = since_start()
    assert 0.0 <= started < 3600.0
    assert planner_budget(60.0, 2.5) == pytest.approx(60.0 - 2.5 - OUTPUT_RESERVE_S)
    with pytest.raises(InvalidInputError, match="start-up took 2.5 s"):
        planner_budget(OUTPUT_RESERVE_S + 2.0, 2.5)


def test_real_touch_rule_keeps_what_the_target_rule_drops():
    """The default touch rule: a candidate whose tips land away from their targets is feasible and
    measured at the real touch (the robot step's contacts); the target rule makes it infeasible;
    everything else about the candidate is the same."""
    real, target = Evaluator(load_scenario(LION)), Evaluator(load_scenario(LION), touch="target")
    # the lion's sweep steps, the plan's seed candidates, include tips that cannot touch their targets
    res = plan_grasp(LION, None, evaluations=24, seed=0, confirm=0, touch="target", record=False)
    only_touch = [c for c in res.candidates if str(c["why"]).startswith("untouchable") and ";" not in str(c["why"])]
    assert only_touch, "the lion's sweep has candidates whose only fault is the touch"
    for c in only_touch[:3]:
        a, b = real(c["palm"], c["grasp"]), target(c["palm"], c["grasp"])
        assert a["feasible"] and not b["feasible"] and "untouchable" in str(b["why"])
        assert a["measure"] == b["measure"] and a["score"] == a["measure"]
    with pytest.raises(InvalidInputError, match="touch"):
        Evaluator(load_scenario(LION), touch="nearby")
