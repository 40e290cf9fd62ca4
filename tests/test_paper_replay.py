"""The paper replay's bookkeeping: failed runs mark themselves and do not block the next one, recordings,
the package layout (graspsim.paper apart from the generic sweep code), and the built-in data lookup."""

import ast
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

import graspsim.paper.experiments as experiments
from graspsim import resources
from graspsim.cli import main
from graspsim.errors import InvalidInputError
from graspsim.paper import load_experiments, register_experiment, replay
from graspsim.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
QUIET = {"progress": False, "log": lambda s: None}


@pytest.fixture
def boom(monkeypatch):
    """A registered experiment that fails (the registry is restored afterwards)."""
    monkeypatch.setattr(experiments, "EXPERIMENTS", dict(load_experiments()))

    @register_experiment("boom", "an experiment that fails")
    def _boom(ctx):
        ctx.run_scenario("planar_c_scale_2.toml")  # a run first: paper.json lists it
        raise RuntimeError("the figure could not be drawn")

    return "boom"


def test_failed_replay_says_so_and_the_next_one_replaces_it(tmp_path, boom, capsys):
    out = tmp_path / "paper"
    with pytest.raises(RuntimeError, match="could not be drawn"):
        replay(out, [boom], **QUIET)
    summary = json.loads((out / "paper.json").read_text())
    assert summary["status"] == "failed"
    assert summary["error"] == "RuntimeError: the figure could not be drawn"
    assert summary["runs"] == {"planar_c_scale_2.toml": "runs/planar_c_scale_2"}
    # not refused, no --force needed: the failed replay is replaced
    assert main(["paper", "--only", "fig7", "--out", str(out), "--no-progress"]) == 0
    assert "replacing the unfinished paper replay" in capsys.readouterr().out
    summary = json.loads((out / "paper.json").read_text())
    assert summary["status"] == "complete" and list(summary["experiments"]) == ["fig7"]
    assert not (out / "runs" / "planar_c_scale_2").exists()
    # a complete replay still needs --force
    assert main(["paper", "--only", "fig7", "--out", str(out), "--no-progress"]) == 2
    assert "--force" in capsys.readouterr().err


def test_a_running_replay_is_refused_unless_its_process_is_gone(tmp_path):
    out = tmp_path / "paper"
    out.mkdir()
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    for pid, refused in ((os.getpid(), True), (gone.pid, False)):
        (out / "paper.json").write_text(json.dumps({"status": "running", "pid": pid, "host": socket.gethostname()}))
        if refused:
            with pytest.raises(InvalidInputError, match="--force"):
                replay(out, ["fig7"], **QUIET)
        else:
            assert replay(out, ["fig7"], **QUIET)["status"] == "complete"


def test_paper_records_each_run_and_lists_the_stack_versions(tmp_path, capsys):
    out = tmp_path / "paper"
    assert main(["paper", "--only", "fig8", "--out", str(out), "--no-progress"]) == 0
    assert "recordings: " in capsys.readouterr().out
    runs = sorted(p.parent.name for p in out.glob("runs/*/run.rrd"))
    assert runs == sorted(load_scenario(resources.scenario_path(f)).name for f in ("planar_c", "planar_half_c"))
    assert all((out / "runs" / r / "map.png").is_file() for r in runs)
    summary = json.loads((out / "paper.json").read_text())
    assert summary["recordings"] is True
    for name in ("numpy", "scipy", "highspy", "trimesh", "mujoco", "mink", "rerun-sdk"):
        assert summary["versions"][name] not in ("", "unknown"), name
    assert main(["paper", "--only", "fig8", "--out", str(out), "--no-progress", "--force", "--no-rrd"]) == 0
    assert not list(out.glob("runs/*/run.rrd")) and json.loads((out / "paper.json").read_text())["recordings"] is False


def test_builtin_data_lookup():
    assert resources.builtin_scenarios() == {p.stem: p for p in sorted((REPO / "scenarios").glob("*.toml"))}
    assert resources.scenario_path("planar_c.toml") == resources.scenario_path("planar_c")
    sc = load_scenario(resources.scenario_path("paper3d_rook"))
    assert sc.object.mesh == resources.object_path("rook", "fine").resolve()
    assert resources.model_path().read_bytes() == (REPO / "models" / "arm_hand.xml").read_bytes()
    for bad, call in (("planar_x", resources.scenario_path), ("cube", resources.object_path),
                      ("hand.xml", resources.model_path), ("meshes", resources.folder)):
        with pytest.raises(InvalidInputError, match="accepted: "):
            call(bad)
    with pytest.raises(InvalidInputError, match="accepted: \\['coarse', 'fine'\\]"):
        resources.object_path("rook", "medium")


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
    return names


def test_the_generic_sweep_code_does_not_know_the_paper_or_its_step_kinds():
    sweep = REPO / "graspsim" / "sweep"
    for path in sweep.glob("*.py"):
        assert not any(n.startswith("graspsim.paper") for n in _imports(path)), path.name
    step = _imports(sweep / "step.py")
    assert not any(n.startswith(("graspsim.sweep.measure_step", "graspsim.sweep.robot_step")) for n in step)
    for gone in ("experiments.py", "planar_paper.py", "paper3d.py", "planar_figure.py"):
        assert not (sweep / gone).exists()
