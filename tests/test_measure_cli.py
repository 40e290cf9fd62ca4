import json
from pathlib import Path


from graspsim.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_measure_prints_m_fatal_spot_and_timing(capsys):
    assert main(["measure", str(ROOT / "scenarios" / "grasp_rook.toml"), "--map"]) == 0
    out = capsys.readouterr().out
    assert "M = +" in out and "force closure: yes" in out and "fatal spot: face" in out
    assert "resistibility map" in out and "ms" in out


def test_measure_json_matches_the_library(capsys):
    import graspsim as g
    from graspsim.objects import builtin_object

    assert main(["measure", str(ROOT / "scenarios" / "grasp_rook.toml"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    ows = g.ObjectWrenchSpace.from_mesh(builtin_object("rook", "coarse"))
    cs = [g.Contact(c["point"], c["normal"], c["friction"], c["max_force"]) for c in data["contacts"]]
    q = g.grasp_quality(ows, cs)
    assert data["force_closure"] and abs(data["measure"] - q.value) < 1e-12
    assert data["fatal"]["face"] == q.fatal.face


def test_measure_not_force_closure_lists_helping_forces(tmp_path, capsys):
    f = tmp_path / "g.toml"
    f.write_text(
        'version = 1\n[object]\npolygon = [[0, 0], [0.04, 0], [0.04, 0.02], [0, 0.02]]\n'
        '[[contacts]]\npoint = [0.01, 0.0]\n[[contacts]]\npoint = [0.03, 0.02]\n'
        '[measure]\nfriction = 0.2\n'
    )
    assert main(["measure", str(f)]) == 0
    out = capsys.readouterr().out
    assert "force closure: no" in out and "least helping force" in out and "face" in out


def test_measure_bad_file_is_a_clean_error(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text("version = 1\n[object]\npolygon = [[0, 0], [1, 0]]\n[[contacts]]\npoint = [0, 0]\n")
    assert main(["measure", str(f)]) == 2
    err = capsys.readouterr().err
    assert "error" in err and "3 points" in err
