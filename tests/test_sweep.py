"""Sweeps end to end through the CLI: results.csv, meta.json, plots, the output-folder policy, interruption."""

import csv
import json

import numpy as np
import pytest

from graspsim.cli import main
from graspsim.errors import ScenarioError
from graspsim.scenario import parse_scenario
from graspsim.sweep import read_csv, register_step, registered_steps, run_sweep
from graspsim.sweep import step as step_mod

# A 100 x 50 mm rectangle pinched across its height; contact 1 slides along the top face.
# Two frictional contacts are force closure exactly when the segment joining them lies inside
# both friction cones: |s| / 0.05 < mu, i.e. |s| < 0.015 m for mu = 0.3.
PINCH = """
version = 1
name = "pinch"
[object]
shape = "rectangle"
params = { width = 0.1, height = 0.05 }
[measure]
friction = 0.3
[[contacts]]
point = [0.0, 0.025]
path = { parameter = "s", direction = [1, 0] }
[[contacts]]
point = [0.0, -0.025]
[sweep]
parameters = [{ name = "s", start = 0.0, stop = 0.03, steps = 7 }]
[plot]
y = ["measure", "inscribed_ball"]
x_unit = "mm"
"""


@pytest.fixture
def scenario_file(tmp_path):
    p = tmp_path / "pinch.toml"
    p.write_text(PINCH)
    return p


def test_run_through_cli_writes_rows_meta_and_plot(tmp_path, scenario_file, capsys):
    out = tmp_path / "out"
    assert main(["run", str(scenario_file), "--out", str(out)]) == 0
    cols = read_csv(out / "results.csv")
    for name in ("step", "s", "measure", "force_closure", "inscribed_ball", "fatal_x", "fatal_y", "time_ms"):
        assert name in cols
    assert np.array_equal(cols["step"], np.arange(7))
    assert np.allclose(cols["s"], np.linspace(0, 0.03, 7))
    fc = cols["force_closure"] == 1
    assert fc.tolist() == [True, True, True, False, False, False, False]
    m = cols["measure"]
    assert np.all(m[:3] > 0) and abs(m[3]) < 1e-9 and np.all(m[4:] < 0)
    assert np.all(np.diff(m) < 0)  # sliding away from opposition only weakens the grasp
    assert np.all(cols["inscribed_ball"][:3] > 0) and np.all(cols["inscribed_ball"][3:] == 0)
    assert np.all(np.isfinite(cols["fatal_x"][fc])) and np.all(np.isnan(cols["fatal_x"][~fc]))
    meta = json.loads((out / "meta.json").read_text())
    assert meta["status"] == "complete" and meta["steps_done"] == 7
    assert len(meta["scenario"]["sha256"]) == 64 and "numpy" in meta["versions"] and meta["wall_time_s"] > 0
    assert (out / "sweep.png").stat().st_size > 1000 and (out / "scenario.toml").read_text() == PINCH
    assert "7 step(s)" in capsys.readouterr().out


def test_existing_output_is_refused_unless_force(tmp_path, scenario_file, capsys):
    out = tmp_path / "out"
    assert main(["run", str(scenario_file), "--out", str(out), "--no-progress"]) == 0
    (out / "stale.png").write_bytes(b"old")
    assert main(["run", str(scenario_file), "--out", str(out), "--no-progress"]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["run", str(scenario_file), "--out", str(out), "--force", "--no-progress"]) == 0
    assert not (out / "stale.png").exists() and (out / "results.csv").exists()


def test_force_never_clears_a_foreign_folder(tmp_path, scenario_file, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    assert main(["run", str(scenario_file), "--out", str(out), "--force", "--no-progress"]) == 2
    assert (out / "thesis.tex").read_text() == "precious"
    assert "does not look like a graspsim output folder" in capsys.readouterr().err


class Stopping:
    """A step that is interrupted at its fourth call."""

    columns = ("value",)
    units = {"value": "N"}

    def __init__(self):
        self.calls = 0

    def __call__(self, params):
        self.calls += 1
        if self.calls == 4:
            raise KeyboardInterrupt
        return {"value": 10 * params["s"]}


def test_interrupted_run_keeps_finished_rows(tmp_path):
    sc = parse_scenario({"version": 1, "object": {"shape": "rectangle"},
                         "contacts": [{"point": [0, 0.025], "path": {"parameter": "s", "direction": [1, 0]}}],
                         "sweep": {"parameters": [{"name": "s", "values": [1.0, 2.0, 3.0, 4.0, 5.0]}]}})
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(sc, out, progress=False, step=Stopping())
    with (out / "results.csv").open() as fh:
        rows = list(csv.reader(fh))
    assert rows == [["step", "s", "value"], ["0", "1.0", "10.0"], ["1", "2.0", "20.0"], ["2", "3.0", "30.0"]]
    meta = json.loads((out / "meta.json").read_text())
    assert meta["status"] == "interrupted" and meta["steps_done"] == 3


def test_registered_step_kinds_are_asked_first(tmp_path, monkeypatch):
    monkeypatch.setattr(step_mod, "_FACTORIES", [f for f in step_mod._FACTORIES if f[0] == "measure"])
    register_step("fake", lambda sc: Stopping() if sc.palm is not None else None)
    assert registered_steps() == ("fake", "measure")
    sc = parse_scenario({"version": 1, "object": {"shape": "rectangle"}, "palm": {"position": [0.6, 0, 0.4], "approach": [1, 0, 0], "up": [0, 0, 1]},
                         "contacts": [{"point": [0, 0.025], "path": {"parameter": "s", "direction": [1, 0]}}],
                         "sweep": {"parameters": [{"name": "s", "values": [1.0, 2.0]}]}})
    res = run_sweep(sc, tmp_path / "o", progress=False)
    assert res.columns == ("step", "s", "value") and res.steps == 2


def test_contact_off_the_surface_and_bad_plot_column(tmp_path, scenario_file, capsys):
    off = scenario_file.with_name("off.toml")
    off.write_text(PINCH.replace("point = [0.0, -0.025]", "point = [0.0, -0.02]"))
    assert main(["run", str(off), "--out", str(tmp_path / "a"), "--no-progress"]) == 2
    assert "off the object's surface" in capsys.readouterr().err
    bad = scenario_file.with_name("badplot.toml")
    bad.write_text(PINCH.replace('y = ["measure", "inscribed_ball"]', 'y = ["quality"]'))
    with pytest.raises(ScenarioError, match="unknown column 'quality'; columns of this sweep: step, s, measure"):
        from graspsim.scenario import load_scenario

        run_sweep(load_scenario(bad), tmp_path / "b", progress=False)


def test_unused_sweep_parameter_is_an_error(tmp_path):
    sc = parse_scenario({"version": 1, "object": {"shape": "rectangle"}, "contacts": [{"point": [0, 0.025]}],
                         "sweep": {"parameters": [{"name": "s", "values": [1.0]}]}})
    with pytest.raises(ScenarioError, match="move no contact"):
        run_sweep(sc, tmp_path / "o", progress=False)
