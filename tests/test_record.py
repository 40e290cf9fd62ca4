"""graspsim.record: the .rrd files of runs, single grasps and robot sweeps, checked with the bundled rerun CLI.

``rerun rrd verify`` must pass; ``rerun rrd print`` must list the expected entity paths
with one row per step; the colours must put the fatal face at the red end. No viewer
is ever started here.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from graspsim.cli import main
from graspsim.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
SCEN = REPO / "scenarios"
_CHUNK = re.compile(r"with (\d+) rows .* - (/\S*) - data columns: \[(.*)\]")


def rerun_cli() -> Path:
    """The ``rerun`` executable next to this Python; skips the test (visibly) when absent."""
    exe = Path(sys.executable).parent / "rerun"
    if not exe.is_file():
        pytest.skip(f"rerun CLI not found next to {sys.executable} (pip install rerun-sdk)")
    return exe


def verify(path: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(rerun_cli()), "rrd", "verify", str(path)], capture_output=True, text=True,
                          timeout=120)


def chunks(path: Path) -> dict[str, dict[str, int]]:
    """``rerun rrd print``: entity path -> {component column -> rows, summed over chunks}."""
    out = subprocess.run([str(rerun_cli()), "rrd", "print", str(path)], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    table: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for line in out.splitlines():
        m = _CHUNK.search(line)
        if m:
            for c in m.group(3).split():
                table[m.group(2)][c] += int(m.group(1))
    return table


def small_planar(tmp_path: Path, steps: int = 5) -> Path:
    text = (SCEN / "planar_c.toml").read_text().replace("steps = 49", f"steps = {steps}")
    path = tmp_path / "planar_small.toml"
    path.write_text(text)
    return path


# ----------------------------------------------------------------------------- runs
def test_run_writes_a_verified_recording_with_every_step(tmp_path):
    rerun_cli()
    out = tmp_path / "run"
    assert main(["run", str(small_planar(tmp_path)), "--out", str(out), "--no-progress"]) == 0
    rrd = out / "run.rrd"
    assert rrd.is_file() and (out / "map.png").stat().st_size > 1000
    res = verify(rrd)
    assert res.returncode == 0, res.stdout + res.stderr
    t = chunks(rrd)
    for entity in ("/world/object/mesh", "/world/object/contacts/points", "/world/object/contacts/cones",
                   "/world/object/contacts/max_force", "/world/object/fatal", "/world/object/helping",
                   "/world/object/colour_bar", "/legend", "/plots/measure", "/plots/force/F1", "/plots/force/F2"):
        assert entity in t, f"{entity} missing; recorded: {sorted(t)}"
    assert t["/plots/measure"]["Scalars:scalars"] == 5
    assert t["/world/object/mesh"]["LineStrips3D:colors"] == 5        # the map, every step
    assert t["/world/object/mesh"]["LineStrips3D:strips"] == 1        # the outline, once (static)
    import json

    assert "run.rrd" in json.loads((out / "meta.json").read_text())["files"]


def test_no_rrd_writes_none(tmp_path):
    out = tmp_path / "run"
    assert main(["run", str(small_planar(tmp_path, 2)), "--out", str(out), "--no-progress", "--no-rrd"]) == 0
    assert not (out / "run.rrd").exists() and not (out / "map.png").exists()
    assert (out / "results.csv").is_file()


def test_measure_rrd_records_the_mesh_once_and_its_map(tmp_path, capsys):
    rerun_cli()
    rrd = tmp_path / "rook.rrd"
    assert main(["measure", str(SCEN / "grasp_rook.toml"), "--rrd", str(rrd)]) == 0
    assert "recording:" in capsys.readouterr().out
    assert verify(rrd).returncode == 0
    t = chunks(rrd)
    mesh = t["/world/object/mesh"]
    assert mesh["Mesh3D:vertex_positions"] == 1 and mesh["Mesh3D:triangle_indices"] == 1
    assert mesh["Mesh3D:vertex_colors"] == 1
    assert t["/world/object/fatal"]["Arrows3D:vectors"] == 1
    assert rrd.with_suffix(".png").is_file()


# ----------------------------------------------------------------------------- colours
def _grasp(name="grasp_rook.toml"):
    from graspsim import grasp_quality
    from graspsim.sweep.measure_step import MeasureStep

    sc = load_scenario(SCEN / name)
    step = MeasureStep(sc)
    contacts = step.contacts({n: 0.0 for n in sc.sweep.names})
    return sc, step.ows, contacts, grasp_quality(step.ows, contacts, edges=8, surface_tol=float("inf"))


def test_fatal_face_is_at_the_red_end(tmp_path):
    from graspsim.record import Recorder

    sc, ows, contacts, q = _grasp()
    assert q.force_closure
    rec = Recorder(tmp_path / "g.rrd", png=False)
    rec.begin(sc)
    rec.log_step(0, {}, {"measure": q.value}, {"ows": ows, "contacts": contacts, "quality": q})
    rec.end()
    colors = rec.last_colors
    assert colors.shape == (len(ows.vertices), 4)
    # plain reference: the per-vertex minimum over the corners, from an independent loop
    from graspsim import resistibility

    r = resistibility(ows, contacts, edges=8, surface_tol=float("inf"))
    ref = np.full(len(ows.vertices), np.inf)
    for k, v in enumerate(ows.corner_vertex):
        ref[v] = min(ref[v], r.corner[k])
    fatal_vertices = ows.face_vertices[q.fatal.face]
    assert np.isclose(min(ref[v] for v in fatal_vertices), ref.min())  # the fatal face holds the weakest vertex
    assert max(colors[v, 0] for v in fatal_vertices) == 255            # fully red ...
    assert min(colors[v, 2] for v in fatal_vertices) == 0              # ... with no blue
    strongest = int(np.argmax(ref))
    assert tuple(colors[strongest, :3]) == (0, 0, 255)
    assert np.isclose(ref.min(), q.value, rtol=1e-6)                   # red end = M newtons


def test_planar_fatal_edge_is_red(tmp_path):
    from graspsim.record import Recorder
    from graspsim.sweep.measure_step import MeasureStep

    sc = load_scenario(small_planar(tmp_path, 1))
    step = MeasureStep(sc)
    row = step({"offset": 0.0})
    rec = Recorder(tmp_path / "p.rrd", png=tmp_path / "p.png")
    rec.begin(sc, step)
    rec.log_step(0, {"offset": 0.0}, row, step.last_state())
    files = rec.end()
    assert row["force_closure"]
    assert tuple(rec.last_colors[row["fatal_face"], :3]) == (255, 0, 0)
    assert files == [tmp_path / "p.rrd", tmp_path / "p.png"]


def test_step_without_contacts_is_grey_not_stale(tmp_path):
    from graspsim.record import Recorder

    sc, ows, contacts, q = _grasp()
    rec = Recorder(tmp_path / "g.rrd", png=False)
    rec.begin(sc)
    rec.log_step(0, {}, {"measure": q.value}, {"ows": ows, "contacts": contacts, "quality": q})
    rec.log_step(1, {}, {}, {"ows": ows, "contacts": ()})
    rec.end()
    assert np.all(rec.last_colors[:, :3] == 128)


def test_bad_state_is_refused(tmp_path):
    from graspsim.errors import InvalidInputError
    from graspsim.record import normalise_state

    with pytest.raises(InvalidInputError, match="accepted"):
        normalise_state({"ows": None, "colour": 1})
    with pytest.raises(InvalidInputError, match="model"):
        normalise_state({"model": object()})
    with pytest.raises(InvalidInputError, match="object_pose"):
        normalise_state({"object_pose": (np.eye(2), np.zeros(3))})
    assert normalise_state(None) is None


# ----------------------------------------------------------------------------- robot
def short_fig15(tmp_path: Path, start: float, stop: float, steps: int) -> Path:
    """The Fig. 15 scenario (with its box mesh) in ``tmp_path``, the palm gap swept over fewer steps."""
    shutil.copy(SCEN / "fig15_box.obj", tmp_path / "fig15_box.obj")
    sweep = f'parameters = [{{ name = "gap", start = {start}, stop = {stop}, steps = {steps} }}]'
    text = re.sub(r"(?m)^parameters = \[.*$", sweep, (SCEN / "fig15_finger_config.toml").read_text())
    path = tmp_path / "fig15.toml"
    path.write_text(text)
    return path


def test_robot_sweep_records_the_posed_arm_and_hand(tmp_path):
    rerun_cli()
    pytest.importorskip("mujoco")
    scenario = short_fig15(tmp_path, 0.10, 0.08, 3)
    out = tmp_path / "run"
    assert main(["run", str(scenario), "--out", str(out), "--no-progress", "--no-plots"]) == 0
    rrd = out / "run.rrd"
    assert verify(rrd).returncode == 0
    t = chunks(rrd)
    robot = [e for e in t if e.startswith("/world/robot/")]
    assert "/world/robot/palm_body/palm_geom" in robot and len(robot) >= 20
    # posed at every step where a geom moved, once where it did not (the arm's base): transforms hold
    assert all(t[e]["Transform3D:translation"] in (1, 3) for e in robot)
    assert t["/world/robot/palm_body/palm_geom"]["Transform3D:translation"] == 3
    assert t["/world/robot/link0/geom_1"]["Transform3D:translation"] == 1
    assert all(t[e]["Mesh3D:vertex_positions"] == 1 for e in robot)    # meshes once
    assert not any(e.endswith("/object") for e in robot)               # the object is drawn with its map
    for i in (1, 2, 3):
        assert t[f"/plots/ik_residual/tip{i}"]["Scalars:scalars"] == 3
        assert t[f"/plots/force/F{i}"]["Scalars:scalars"] == 3
    assert t["/world/object"]["Transform3D:translation"] == 1   # the object stays put: logged once
    assert t["/world/object/mesh"]["Mesh3D:vertex_colors"] == 3


# ----------------------------------------------------------------------------- beside the sweep
def _same_recording(a: Path, b: Path, tmp_path: Path) -> subprocess.CompletedProcess:
    """``rerun rrd compare --unordered`` of both files after ``rerun rrd optimize`` (chunk boundaries
    depend on when the columns were sent, not on what they hold)."""
    opt = []
    for k, p in enumerate((a, b)):
        out = tmp_path / f"opt{k}.rrd"
        with out.open("wb") as fh:
            subprocess.run([str(rerun_cli()), "rrd", "optimize", str(p)], stdout=fh, check=True, timeout=120)
        opt.append(out)
    return subprocess.run([str(rerun_cli()), "rrd", "compare", "--unordered", *map(str, opt)],
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("kind", ["planar", "robot"])
def test_background_recording_is_the_inline_one(tmp_path, kind):
    """The writer in a child process beside the sweep records exactly what it records in the sweep's
    process: the same entities, values and colours (after compaction), the same PNG."""
    from graspsim.record import Recorder, background_available
    from graspsim.sweep import run_sweep

    rerun_cli()
    if not background_available():
        pytest.skip("no fork or one CPU: recordings are written in the sweep's process")
    path = small_planar(tmp_path, 4) if kind == "planar" else short_fig15(tmp_path, 0.10, 0.08, 3)
    sc = load_scenario(path)
    recs = {}
    for bg in (False, True):
        out = tmp_path / f"bg{int(bg)}"
        recs[bg] = Recorder(out / "run.rrd", background=bg)
        run_sweep(sc, out, force=True, progress=False, plots=False, recorder=recs[bg])
    assert recs[True].background and not recs[False].background
    assert recs[True].steps == recs[False].steps == len(sc.sweep)
    assert np.array_equal(recs[True].last_colors, recs[False].last_colors)
    assert (tmp_path / "bg1" / "run.png").read_bytes() == (tmp_path / "bg0" / "run.png").read_bytes()
    same = _same_recording(tmp_path / "bg0" / "run.rrd", tmp_path / "bg1" / "run.rrd", tmp_path)
    assert same.returncode == 0, same.stdout[-2000:] + same.stderr[-2000:]
    # and the comparison can fail: a recording of one step is a different one
    short = tmp_path / "short"
    rec = Recorder(short / "one.rrd", background=True)
    rec.begin(sc)
    rec.log_step(0, {}, {"measure": 1.0}, None)
    rec.end()
    assert _same_recording(tmp_path / "bg0" / "run.rrd", short / "one.rrd", tmp_path).returncode != 0


def test_background_writer_error_is_raised_in_the_sweep(tmp_path, monkeypatch):
    from graspsim.record import Recorder, RecordingError, background_available
    from graspsim.record.writer import Writer
    from graspsim.sweep import run_sweep

    if not background_available():
        pytest.skip("no fork or one CPU")

    def boom(self, *a, **k):
        raise RuntimeError("writer exploded")

    monkeypatch.setattr(Writer, "log_step", boom)   # the forked child has it too
    rec = Recorder(tmp_path / "out" / "run.rrd", background=True)
    with pytest.raises(RecordingError, match="writer exploded"):
        run_sweep(load_scenario(small_planar(tmp_path, 3)), tmp_path / "out", force=True, progress=False,
                  plots=False, recorder=rec)


def test_background_child_that_dies_is_reported(tmp_path):
    import os
    import signal

    from graspsim.record import Recorder, RecordingError, background_available

    if not background_available():
        pytest.skip("no fork or one CPU")
    rec = Recorder(tmp_path / "run.rrd", background=True)
    rec.begin(None)
    os.kill(rec._proc.pid, signal.SIGKILL)
    rec._proc.join(10)
    with pytest.raises(RecordingError, match="died"):
        rec.log_step(0, {}, {"measure": 1.0}, None)
    assert rec.end() == []   # nothing left to wait for


def test_background_end_keeps_every_step_handed_over(tmp_path):
    """``end`` right after the last ``log_step`` (as after Ctrl-C, from the runner's ``finally``) still
    records every step the sweep handed over."""
    from graspsim.record import Recorder, background_available

    rerun_cli()
    if not background_available():
        pytest.skip("no fork or one CPU")
    rec = Recorder(tmp_path / "run.rrd", background=True)
    rec.begin(None)
    for i in range(7):
        rec.log_step(i, {}, {"measure": float(i)}, None)
    assert rec.end() == [tmp_path / "run.rrd"]
    assert verify(tmp_path / "run.rrd").returncode == 0
    assert chunks(tmp_path / "run.rrd")["/plots/measure"]["Scalars:scalars"] == 7


def test_background_refuses_a_state_it_cannot_hand_over(tmp_path):
    import threading

    from graspsim import Contact, ObjectWrenchSpace
    from graspsim.record import Recorder, RecordingError, background_available

    if not background_available():
        pytest.skip("no fork or one CPU")
    ows = ObjectWrenchSpace.from_polygon([[0, 0], [1, 0], [1, 1], [0, 1]])
    c = Contact([0.5, 0.0], [0.0, -1.0], 0.5, 1.0)
    rec = Recorder(tmp_path / "run.rrd", background=True)
    rec.begin(None)
    bad = {"ows": ows, "contacts": [c], "skip_geoms": ("object",), "quality": threading.Lock()}
    with pytest.raises(RecordingError, match="background=False"):
        rec.log_step(0, {}, {"measure": 1.0}, bad)
    rec.end()
