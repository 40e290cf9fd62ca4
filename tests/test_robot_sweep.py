"""Robot scenarios: the [robot]/[palm]/[grasp] readers, and a 3D sweep end to end through the CLI."""

import numpy as np
import pytest
import trimesh

from graspsim.cli import main
from graspsim.errors import ScenarioError
from graspsim.scenario import parse_scenario
from graspsim.scenario.robot_sections import DriveSpec, GraspSpec, PalmSpec, RobotSpec
from graspsim.sweep import make_step, read_csv

BOX = (0.06, 0.08, 0.06)

# Fig. 15 geometry (docs/robot.md): the palm faces a box along world +x, the gap is swept.
# The last gap is beyond the fingers' reach (about 0.105 m), so its row must be flagged.
SCENARIO = """
version = 1
name = "box_gap"
[object]
mesh = "box.stl"
[robot]
object_position = [0.75, 0.0, 0.55]
ik = { max_iters = 60 }
[palm]
position = [0.72, 0.0, 0.55]
approach = [1.0, 0.0, 0.0]
up = [0.0, 0.0, 1.0]
path = { parameter = "gap", direction = [-1.0, 0.0, 0.0] }
[[contacts]]
point = [0.0, 0.0, 0.03]
[[contacts]]
point = [0.0, -0.025, -0.03]
[[contacts]]
point = [0.0, 0.025, -0.03]
[sweep]
parameters = [{ name = "gap", values = [0.09, 0.08, 0.07, 0.13] }]
[plot]
y = ["measure", "F_1"]
"""


@pytest.fixture
def box_dir(tmp_path):
    trimesh.creation.box(extents=BOX).export(tmp_path / "box.stl")
    return tmp_path


def test_sweep_through_the_cli(box_dir, capsys):
    (box_dir / "s.toml").write_text(SCENARIO)
    out = box_dir / "out"
    assert main(["run", str(box_dir / "s.toml"), "--out", str(out), "--no-progress", "--no-rrd"]) == 0
    cols = read_csv(out / "results.csv")
    for name in ("step", "gap", "converged", "error", "residual_1", "residual_3", "F_1", "F_2", "F_3",
                 "measure", "force_closure", "fatal_face", "fatal_x", "fatal_fz", "penetration",
                 "q_a1", "q_f3_dist", "c1_x", "palm_x", "ik_ms", "time_ms"):
        assert name in cols, name
    assert "inscribed_ball" not in cols  # not plotted, not asked for: not computed
    assert np.array_equal(cols["step"], np.arange(4))
    ok = cols["converged"] == 1
    assert ok.tolist() == [True, True, True, False]
    for c in ("F_1", "F_2", "F_3", "measure", "fatal_x", "residual_1"):
        assert np.all(np.isfinite(cols[c][ok])), c
    assert np.all(cols["residual_1"][ok] <= 1e-4)
    # a pinch of the box is force closure, and the forces follow the lever law of docs/robot.md:
    # F_1 = 1 N m / (gap + 0.03 m - 0.02 m)
    assert np.all(cols["force_closure"][ok] == 1) and np.all(cols["measure"][ok] > 0)
    assert np.allclose(cols["F_1"][ok], 1.0 / (cols["gap"][ok] + 0.01), rtol=2e-3)
    assert np.all(np.diff(cols["measure"][ok]) > 0)  # closer palm, stronger grasp
    assert np.isclose(cols["palm_x"][0], 0.72 - 0.09)
    # the unreachable step: flagged, no measure, the reason written
    assert np.isnan(cols["measure"][3]) and np.isnan(cols["F_1"][3]) and cols["residual_1"][3] > 1e-3
    text = (out / "results.csv").read_text().splitlines()[4]
    assert "unreachable" in text and "finger 1" in text
    assert (out / "sweep.png").stat().st_size > 1000
    assert "4 step(s)" in capsys.readouterr().out


def test_grasp_section_drives_the_taxonomy(box_dir):
    data = {
        "version": 1, "object": {"mesh": "box.stl"},
        "robot": {"object_position": [0.75, 0.0, 0.55]},
        "palm": {"frame": "object", "position": [-0.1, 0.0, 0.0], "approach": [1, 0, 0], "up": [0, 0, 1]},
        "grasp": {"type": "pinch", "params": {"depth": 0.1, "offsets": [0.0, 0.02, 0.02]},
                  "drive": [{"parameter": "s", "param": "offsets", "finger": 3, "scale": -1.0}]},
        "sweep": {"parameters": [{"name": "s", "values": [0.0, 0.04]}]},
    }
    sc = parse_scenario(data, source=box_dir / "g.toml")
    assert isinstance(sc.grasp, GraspSpec) and sc.grasp.drive == (DriveSpec("s", "offsets", 3, -1.0),)
    assert sc.grasp.params_at({"s": 0.04})["offsets"] == pytest.approx([0.0, 0.02, -0.02])
    kind, step = make_step(sc)
    assert kind == "robot"
    rows = [step({"s": s}) for s in (0.0, 0.04)]
    # palm y is world -y here: finger 3 at palm y = 0.02 -> -0.02 sits at object y = -0.02 -> +0.02
    assert rows[0]["c3_y"] == pytest.approx(-0.02) and rows[1]["c3_y"] == pytest.approx(0.02)
    assert rows[0]["c1_z"] == pytest.approx(BOX[2] / 2) and rows[0]["c2_z"] == pytest.approx(-BOX[2] / 2)
    assert all(r["converged"] for r in rows)
    # fingers 2 and 3 on one spot against finger 1 cannot resist twisting; spread apart they can
    assert rows[0]["force_closure"] is False and rows[1]["force_closure"] is True


def test_ray_miss_is_a_flagged_row(box_dir):
    data = {
        "version": 1, "object": {"mesh": "box.stl"},
        "palm": {"frame": "object", "position": [-0.1, 0.0, 0.0], "approach": [1, 0, 0], "up": [0, 0, 1]},
        "grasp": {"type": "pinch", "params": {"depth": 0.1, "offsets": [0.0, 0.2, 0.0]}},
    }
    _, step = make_step(parse_scenario(data, source=box_dir / "g.toml"))
    row = step({})
    assert row["converged"] is False and "misses the object" in row["error"] and "measure" not in row


GOOD = {
    "version": 1, "object": {"mesh": "box.stl"},
    "robot": {"object_quat": [1, 0, 0, 0], "warm_start": False, "ik": {"tol": 2e-4, "max_iters": 50}},
    "palm": {"position": [0.6, 0, 0.5], "quat": [0.5, 0.5, 0.5, 0.5], "hold": False},
    "contacts": [{"point": [0, 0, 0.03]}, {"point": [0, 0, -0.03]}, {"point": [0, 0.02, -0.03]}],
}


def _with(section, **changes):
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in GOOD.items()}
    data[section].update(changes)
    return data


def test_sections_parse(box_dir):
    sc = parse_scenario(GOOD, source=box_dir / "x.toml")
    assert isinstance(sc.robot, RobotSpec) and isinstance(sc.palm, PalmSpec)
    assert sc.robot.ik == {"tol": 2e-4, "max_iters": 50} and sc.robot.warm_start is False
    assert sc.robot.model is None and sc.robot.inscribed_ball is None and sc.palm.hold is False
    R, t = sc.palm.at({})
    # quaternion (0.5, 0.5, 0.5, 0.5): x -> y, y -> z, z -> x
    assert np.allclose(R, [[0, 0, 1], [1, 0, 0], [0, 1, 0]]) and np.allclose(t, [0.6, 0, 0.5])
    axes = parse_scenario(_with("palm", quat=None) | {"palm": {"position": [0, 0, 0], "approach": [0, 0, -2],
                                                                "up": [1, 0, 1]}}, source=box_dir / "x.toml")
    R, _ = axes.palm.at({})
    assert np.allclose(R[:, 2], [0, 0, -1]) and np.allclose(R[:, 0], [1, 0, 0]) and np.isclose(np.linalg.det(R), 1)


@pytest.mark.parametrize("section, changes, message", [
    ("robot", {"colour": "red"}, r"\[robot\]: unknown key 'colour'; accepted: model, object_position, object_quat, ik"),
    ("robot", {"warm_start": "yes"}, r"\[robot\] warm_start: must be true or false, got string 'yes'"),
    ("robot", {"object_position": [1, 2]}, r"\[robot\] object_position: must be an array of 3 numbers"),
    ("robot", {"ik": {"tolerance": 1}}, r"\[robot.ik\]: unknown key 'tolerance'; accepted: tol, max_iters"),
    ("robot", {"ik": {"max_iters": 2.5}}, r"\[robot.ik\] max_iters: must be an integer, got number 2.5"),
    ("robot", {"model": "nothere.xml"}, r"\[robot\] model: robot model file not found"),
    ("palm", {"frame": "hand"}, r"\[palm\] frame: must be one of 'world', 'object', got 'hand'"),
    ("palm", {"approach": [1, 0, 0]}, r"\[palm\]: give the orientation either as 'approach' and 'up'"),
    ("palm", {"position": "here"}, r"\[palm\] position: must be an array of 3 numbers"),
    ("palm", {"path": {"parameter": "g", "direction": [0, 0, 0]}}, r"\[palm.path\] direction: must not be the zero"),
    ("palm", {"hold": 1}, r"\[palm\] hold: must be true or false, got integer 1"),
])
def test_bad_sections_name_the_key(box_dir, section, changes, message):
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(_with(section, **changes), source=box_dir / "x.toml")


@pytest.mark.parametrize("grasp, message", [
    ({"type": "fist"}, r"\[grasp\] type: must be one of 'pinch', 'spherical', got 'fist'"),
    ({"type": "pinch", "params": {"width": 1}}, r"\[grasp.params\]: unknown key 'width'; accepted: depth, offsets"),
    ({"type": "pinch", "params": {"depth": "deep"}}, r"\[grasp.params\] depth: must be a number, got string"),
    ({"type": "spherical", "drive": [{"parameter": "s", "param": "offsets"}]},
     r"\[\[grasp.drive\]\] #1 param: must be one of 'depth', 'angles', 'tilt', got 'offsets'"),
    ({"type": "pinch", "drive": [{"parameter": "s", "param": "offsets", "finger": 4}]},
     r"\[\[grasp.drive\]\] #1 finger: must be 1, 2 or 3, got 4"),
    ({"type": "pinch", "drive": [{"parameter": "s", "param": "offsets", "speed": 1}]},
     r"\[\[grasp.drive\]\] #1: unknown key 'speed'; accepted: parameter, param, finger, scale"),
])
def test_bad_grasp_sections(box_dir, grasp, message):
    data = {"version": 1, "object": {"mesh": "box.stl"}, "grasp": grasp}
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(data, source=box_dir / "x.toml")


def test_step_checks_the_sweep_and_the_targets(box_dir):
    src = box_dir / "x.toml"
    moving = _with("palm", path={"parameter": "gap", "direction": [1, 0, 0]})
    with pytest.raises(ScenarioError, match=r"'gap' not declared in \[sweep\]"):
        make_step(parse_scenario(moving, source=src))
    idle = GOOD | {"sweep": {"parameters": [{"name": "s", "values": [0.0, 1.0]}]}}
    with pytest.raises(ScenarioError, match=r"sweep parameter\(s\) 's' move nothing"):
        make_step(parse_scenario(idle, source=src))
    two = GOOD | {"contacts": GOOD["contacts"][:2]}
    with pytest.raises(ScenarioError, match="need exactly 3 \\[\\[contacts\\]\\] blocks"):
        make_step(parse_scenario(two, source=src))
    no_palm = {"version": 1, "object": {"mesh": "box.stl"}, "grasp": {"type": "pinch"}}
    with pytest.raises(ScenarioError, match=r"\[grasp\] needs a \[palm\] pose"):
        make_step(parse_scenario(no_palm, source=src))
    planar = {"version": 1, "object": {"shape": "rectangle"}, "robot": {},
              "contacts": [{"point": [0, 0.025]}, {"point": [0, -0.025]}, {"point": [0.05, 0]}]}
    with pytest.raises(ScenarioError, match="need a 3D \\[object\\] mesh"):
        make_step(parse_scenario(planar, source=src))
