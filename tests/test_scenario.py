"""Scenario parser: good files (every file in scenarios/ included) and each kind of bad file."""

from pathlib import Path

import pytest

from graspsim.errors import ScenarioError
from graspsim.scenario import RESERVED_SECTIONS, load_scenario, parse_scenario, register_section
from graspsim.scenario import loader as loader_mod

REPO = Path(__file__).resolve().parents[1]

GOOD = """
version = 1
name = "square"

[object]
polygon = [[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]]

[measure]
friction = 0.5
max_force = 2.0

[[contacts]]
point = [0.05, 0.0]
path = { parameter = "s", direction = [2.0, 0.0] }

[[contacts]]
point = [0.05, 0.1]
max_force = 3.0

[sweep]
parameters = [{ name = "s", start = -0.01, stop = 0.01, steps = 5 }]

[plot]
y = ["measure", "inscribed_ball"]
x_unit = "mm"
"""


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_good_file_is_parsed(tmp_path):
    sc = load_scenario(write(tmp_path, GOOD))
    assert sc.name == "square" and sc.dim == 2 and sc.version == 1
    assert sc.object.kind == "polygon" and len(sc.object.polygon) == 4
    c1, c2 = sc.contacts
    assert c1.friction == 0.5 and c1.max_force == 2.0 and c2.max_force == 3.0
    assert c1.path.direction == (1.0, 0.0)  # normalised
    assert sc.sweep.parameters[0].values == pytest.approx((-0.01, -0.005, 0.0, 0.005, 0.01))
    assert c1.point_at({"s": 0.005}) == pytest.approx((0.055, 0.0))
    assert sc.plot.x == "s" and sc.plot.y == ("measure", "inscribed_ball")
    assert sc.measure.origin is None and sc.robot is None and len(sc.sha256) == 64


def test_grid_and_zip_sweeps():
    base = {"version": 1, "object": {"shape": "rectangle"}, "contacts": [{"point": [0, 0.025]}]}
    p = [{"name": "a", "values": [1, 2, 3]}, {"name": "b", "values": [10, 20, 30]}]
    grid = parse_scenario({**base, "sweep": {"parameters": p}}).sweep
    zipped = parse_scenario({**base, "sweep": {"parameters": p, "mode": "zip"}}).sweep
    assert len(grid) == 9 and len(list(grid.points())) == 9
    assert list(zipped.points()) == [{"a": 1, "b": 10}, {"a": 2, "b": 20}, {"a": 3, "b": 30}]


@pytest.mark.parametrize("path", sorted((REPO / "scenarios").glob("*.toml")), ids=lambda p: p.name)
def test_every_shipped_scenario_parses(path):
    sc = load_scenario(path)
    assert (sc.contacts or sc.grasp is not None) and sc.name


def test_mesh_path_resolved_relative_to_the_file(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "box.stl").write_text("solid x\nendsolid x\n")
    text = 'version = 1\n[object]\nmesh = "box.stl"\n[[contacts]]\npoint = [0, 0, 0]\n'
    sc = load_scenario(write(tmp_path / "sub", text))
    assert sc.object.mesh == (tmp_path / "sub" / "box.stl").resolve() and sc.dim == 3
    with pytest.raises(ScenarioError, match="mesh file not found"):
        load_scenario(write(tmp_path, text))  # no box.stl next to this one


BAD = [
    ("unknown top key", "colour = 1\n" + GOOD, r"top level: unknown key 'colour'; accepted: version, name"),
    ("unknown object key", GOOD.replace("[object]", "[object]\nshap = 1"), r"\[object\]: unknown key 'shap'; accepted: shape"),
    ("unknown contact key", GOOD.replace("max_force = 3.0", "maxforce = 3.0"), r"\[\[contacts\]\] #2: unknown key 'maxforce'"),
    ("missing version", GOOD.replace("version = 1", ""), "missing required key 'version'"),
    ("future version", GOOD.replace("version = 1", "version = 9"), "reads scenario version 1"),
    ("missing object", GOOD.replace("[object]\npolygon = [[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]]", ""), r"missing required section \[object\]"),
    ("two object kinds", GOOD.replace("[object]", '[object]\nshape = "letter_c"'), "exactly one of 'shape', 'polygon', 'mesh'"),
    ("wrong type", GOOD.replace("friction = 0.5", 'friction = "high"'), r"\[measure\] friction: must be a number, got string 'high'"),
    ("negative force", GOOD.replace("max_force = 3.0", "max_force = -3.0"), "max_force: must be > 0"),
    ("point size", GOOD.replace("point = [0.05, 0.1]", "point = [0.05, 0.1, 0]"), "point: must be an array of 2 numbers"),
    ("missing point", GOOD.replace("point = [0.05, 0.1]", ""), "missing required key 'point'"),
    ("unknown parameter", GOOD.replace('parameter = "s"', 'parameter = "t"'), "names no sweep parameter; declared in \\[sweep\\]: s"),
    ("zero direction", GOOD.replace("direction = [2.0, 0.0]", "direction = [0, 0]"), "direction: must not be the zero vector"),
    ("unknown shape", GOOD.replace("polygon = [[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]]", 'shape = "blob"'), "must be one of 'half_c', 'letter_c'"),
    ("bad shape param", GOOD.replace("polygon = [[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]]", 'shape = "letter_c"\nparams = { radius = 1 }'), r"\[object.params\]: unknown key 'radius'; accepted: width, height, thickness"),
    ("bad shape value", GOOD.replace("polygon = [[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]]", 'shape = "letter_c"\nparams = { thickness = 0.5 }'), "thickness"),
    ("bad plot column unit", GOOD.replace('x_unit = "mm"', 'x_unit = "inch"'), "x_unit: must be one of 'm', 'cm', 'mm'"),
    ("steps zero", GOOD.replace("steps = 5", "steps = 0"), "steps: must be >= 1"),
    ("values and range", GOOD.replace("steps = 5", "steps = 5, values = [1]"), "either 'values' or"),
    ("not toml", "version = = 1", "not a valid TOML file"),
    ("no contacts", 'version = 1\n[object]\nshape = "letter_c"\n', r"at least one \[\[contacts\]\]"),
    ("bad origin", GOOD.replace("friction = 0.5", 'origin = "middle"'), 'origin: must be "centroid" or an array of 2'),
]


@pytest.mark.parametrize("text,pattern", [(t, p) for _, t, p in BAD], ids=[n for n, _, _ in BAD])
def test_bad_files_name_file_section_and_key(tmp_path, text, pattern):
    path = write(tmp_path, text, "bad.toml")
    with pytest.raises(ScenarioError, match=pattern) as info:
        load_scenario(path)
    assert str(info.value).startswith(str(path.resolve()))


def test_missing_file():
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario("no/such/file.toml")


def test_reserved_sections_are_kept_and_validated_by_registered_readers(tmp_path, monkeypatch):
    text = GOOD + '\n[palm]\nposition = [0, 0, 0.2]\n'
    monkeypatch.setattr(loader_mod, "_SECTION_READERS", {})
    assert load_scenario(write(tmp_path, text)).palm == {"position": [0, 0, 0.2]}

    def reader(table, source, base_dir):
        if "position" not in table:
            raise ScenarioError(f"{source}: [palm]: missing required key 'position'")
        return tuple(table["position"])

    register_section("palm", reader)
    assert load_scenario(write(tmp_path, text)).palm == (0, 0, 0.2)
    with pytest.raises(ScenarioError, match=r"\[palm\]: missing"):
        load_scenario(write(tmp_path, GOOD + "\n[palm]\nup = [1, 0, 0]\n"))
    with pytest.raises(ScenarioError, match="reserved sections"):
        register_section("camera", reader)
    assert set(RESERVED_SECTIONS) == {"robot", "palm", "grasp"}
