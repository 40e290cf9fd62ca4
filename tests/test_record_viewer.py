"""graspsim view / replay: argument handling and path resolution, the viewer spawn patched (never started)."""

from __future__ import annotations

from pathlib import Path

import pytest

from graspsim.cli import main
from graspsim.errors import InvalidInputError
from graspsim.record import viewer

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def spawned(monkeypatch):
    calls: list[list[Path]] = []
    monkeypatch.setattr(viewer, "spawn_viewer", lambda files: calls.append(list(files)))
    monkeypatch.setattr(viewer, "check_display", lambda env=None: None)   # as if a display were there
    return calls


def test_resolve_run_folder_file_and_tree(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "run.rrd").write_bytes(b"x")
    (run / "other.rrd").write_bytes(b"x")
    assert viewer.resolve_recordings(run) == [run / "run.rrd"]
    assert viewer.resolve_recordings(run / "other.rrd") == [run / "other.rrd"]
    tree = tmp_path / "tree"
    for name in ("b", "a"):
        (tree / "runs" / name).mkdir(parents=True)
        (tree / "runs" / name / "run.rrd").write_bytes(b"x")
    assert viewer.resolve_recordings(tree) == [tree / "runs/a/run.rrd", tree / "runs/b/run.rrd"]


def test_resolve_refuses_what_is_no_recording(tmp_path):
    (tmp_path / "results.csv").write_text("step\n")
    with pytest.raises(InvalidInputError, match="not a rerun recording"):
        viewer.resolve_recordings(tmp_path / "results.csv")
    with pytest.raises(InvalidInputError, match="holds no recording"):
        viewer.resolve_recordings(tmp_path)
    with pytest.raises(InvalidInputError, match="does not exist"):
        viewer.resolve_recordings(tmp_path / "nope")


def test_view_command_spawns_on_the_resolved_file(tmp_path, spawned, capsys):
    (tmp_path / "run.rrd").write_bytes(b"x")
    assert main(["view", str(tmp_path)]) == 0
    assert spawned == [[tmp_path / "run.rrd"]]
    assert main(["view", str(tmp_path), "--print"]) == 0
    assert len(spawned) == 1 and str(tmp_path / "run.rrd") in capsys.readouterr().out
    assert main(["view", str(tmp_path / "missing")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert len(spawned) == 1


def test_rerun_executable_is_found_next_to_python():
    exe = viewer.rerun_executable()
    if exe is None:
        pytest.skip("rerun CLI not installed")
    assert exe.name == "rerun" and exe.is_file()


def test_replay_resolves_names():
    from graspsim.commands.replay import resolve

    kind, exp = resolve("fig8")
    assert kind == "experiment" and exp.name == "fig8"
    kind, path = resolve("grasp_rook")
    assert kind == "scenario" and path.name == "grasp_rook.toml"
    kind, path = resolve("rook")  # the paper's scenario wins over the single-grasp file
    assert kind == "scenario" and path.stem.startswith(("paper", "fig")) and "rook" in path.stem
    with pytest.raises(InvalidInputError, match="accepted"):
        resolve("teapot")


def test_replay_scenario_records_and_opens(tmp_path, spawned, capsys):
    out = tmp_path / "rep"
    assert main(["replay", "grasp_rook", "--out", str(out), "--no-progress"]) == 0
    files = [out / "runs" / "grasp_rook" / "run.rrd"]
    assert spawned == [files] and files[0].is_file()
    assert (out / "runs" / "grasp_rook" / "map.png").is_file()
    assert main(["replay", "grasp_rook", "--out", str(out), "--no-progress", "--no-view"]) == 2  # not empty
    assert main(["replay", "grasp_rook", "--out", str(out), "--no-progress", "--no-view", "--force"]) == 0
    assert len(spawned) == 1


def test_replay_demo_scenario_is_a_valid_sweep_on_the_surface(tmp_path):
    from graspsim.commands.replay import demo_scenario
    from graspsim.scenario import load_scenario
    from graspsim.sweep.measure_step import MeasureStep

    path = tmp_path / "demo.toml"
    path.write_text(demo_scenario("boomerang", steps=3))
    sc = load_scenario(path)
    assert len(sc.sweep) == 3 and len(sc.contacts) == 3
    step = MeasureStep(sc)
    c0 = step.contacts({"slide": 0.0})
    assert (c0[1].point == c0[2].point).all()  # finger 3 starts on finger 2
    c1 = step.contacts({"slide": sc.sweep.parameters[0].values[-1]})
    assert c1[2].point[1] < c0[2].point[1]   # ... and slides along -y


def test_replay_list(capsys):
    assert main(["replay", "--list"]) == 0
    out = capsys.readouterr().out
    assert "fig8" in out and "dolphin" in out
