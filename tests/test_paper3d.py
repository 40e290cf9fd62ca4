"""The 3D paper replay (Figs. 13 and 15): scenario files, the findings helper, the Fig. 15 experiment."""

import json
from pathlib import Path

import numpy as np
import pytest

from graspsim.scenario import load_scenario
from graspsim.scenario.robot_sections import GraspSpec, PalmSpec
from graspsim.paper import EXPERIMENT_MODULES, load_experiments, replay
from graspsim.paper.paper3d import FIG13, FIG15, sweep_findings

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def test_experiments_are_registered_after_the_planar_ones():
    assert EXPERIMENT_MODULES.index("graspsim.paper.paper3d") > EXPERIMENT_MODULES.index("graspsim.paper.planar")
    assert {"fig8", "fig13", "fig15"} <= set(load_experiments())


@pytest.mark.parametrize("file", [f for _, f, *_ in FIG13])
def test_fig13_scenarios_sweep_a_taxonomy_parameter(file):
    sc = load_scenario(SCENARIOS / file)
    assert isinstance(sc.grasp, GraspSpec) and isinstance(sc.palm, PalmSpec)
    assert 30 <= len(sc.sweep) <= 60
    assert sc.object.mesh.name.endswith("_fine.stl")
    assert {d.parameter for d in sc.grasp.drive} == set(sc.sweep.names)
    first, last = (dict(zip(sc.sweep.names, v)) for v in (
        [p.values[0] for p in sc.sweep.parameters], [p.values[-1] for p in sc.sweep.parameters]))
    a, b = sc.grasp.params_at(first), sc.grasp.params_at(last)
    key = sc.grasp.drive[0].param
    # the sweep starts with finger 3 on finger 2's contact ...
    assert a[key][1] == pytest.approx(a[key][2])
    # ... and ends in a symmetric configuration about finger 1
    if sc.grasp.type == "spherical":
        assert b[key][2] - b[key][0] == pytest.approx(2 * np.pi - (b[key][1] - b[key][0]))
    else:
        assert b[key][1] - b[key][0] == pytest.approx(b[key][0] - b[key][2])


def test_sweep_findings_on_a_known_curve():
    x = np.linspace(0.0, 4.0, 5)
    cols = {"measure": np.array([-1.0, -0.5, 0.5, 1.0, 2.0]), "converged": np.ones(5),
            "force_closure": np.array([0, 0, 1, 1, 1]), "penetration": np.zeros(5), "measure_ms": np.ones(5),
            **{f"F_{i}": np.full(5, float(i)) for i in (1, 2, 3)}}
    f = sweep_findings(x, cols)
    assert f["zero_crossing"] == pytest.approx(1.5) and f["force_closure"] == 3
    assert f["roughness"] == pytest.approx(1.0) and f["max_jump_N"] == pytest.approx(1.0)
    cols["measure"] = np.array([-1.0, 0.5, -0.5, 1.0, 2.0])  # not monotone: rougher
    cols["converged"] = np.array([1, 1, 1, 1, 0])             # the last step unreachable: ignored
    g = sweep_findings(x, cols)
    assert g["roughness"] == pytest.approx(4.0 / 2.0) and g["converged"] == 4 and g["measure_last_N"] == 1.0


def test_fig15_replay(tmp_path):
    summary = replay(tmp_path / "paper", ["fig15"], progress=False, log=lambda s: None)
    f = summary["experiments"]["fig15"]["findings"]
    assert (tmp_path / "paper" / "fig15_finger_config.png").stat().st_size > 1000
    assert f["unreachable_steps"] == 0
    assert f["forces_increase_as_palm_approaches"] and f["measure_increases_as_palm_approaches"]
    # the scenario reproduces graspsim.robot.finger_config, and F_1 follows the lever law
    assert f["max_abs_difference_vs_finger_config_N"]["forces"] < 1e-6
    assert f["F1_max_relative_error_vs_lever_law"] < 2e-3
    assert json.loads((tmp_path / "paper" / "paper.json").read_text())["status"] == "complete"
    sc = load_scenario(SCENARIOS / FIG15)
    assert sc.palm.path is not None and len(sc.contacts) == 3
