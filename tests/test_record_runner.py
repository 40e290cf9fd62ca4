"""The runner's recorder hook: begin once, log_step per finished step with the step's state, end always."""

from __future__ import annotations

from pathlib import Path

import pytest

from graspsim.scenario import load_scenario
from graspsim.sweep import run_sweep

REPO = Path(__file__).resolve().parents[1]


class FakeRecorder:
    def __init__(self):
        self.calls = []

    def begin(self, scenario, step):
        self.calls.append(("begin", scenario.name, step))

    def log_step(self, index, params, row, extra):
        self.calls.append(("log", index, dict(params), row, extra))

    def end(self):
        self.calls.append(("end",))
        return [Path("x.rrd")]


def _small(tmp_path, steps=3):
    p = tmp_path / "s.toml"
    p.write_text((REPO / "scenarios" / "planar_c.toml").read_text().replace("steps = 49", f"steps = {steps}"))
    return load_scenario(p)


def test_hook_gets_every_step_and_the_state(tmp_path):
    rec = FakeRecorder()
    res = run_sweep(_small(tmp_path), tmp_path / "out", progress=False, plots=False, recorder=rec)
    kinds = [c[0] for c in rec.calls]
    assert kinds == ["begin", "log", "log", "log", "end"]
    logs = [c for c in rec.calls if c[0] == "log"]
    assert [c[1] for c in logs] == [0, 1, 2]
    assert [c[2]["offset"] for c in logs] == pytest.approx([0.0, 0.006, 0.012])
    for c in logs:
        state = c[4]
        assert set(state) >= {"ows", "contacts", "quality"}
        assert state["quality"].value == pytest.approx(c[3]["measure"])
        assert len(state["contacts"]) == 2
    import json

    assert "x.rrd" in json.loads(res.meta.read_text())["files"]


def test_hook_end_runs_when_a_step_fails(tmp_path):
    rec = FakeRecorder()
    sc = _small(tmp_path)

    class Boom:
        columns, units = ("measure", "inscribed_ball"), {"measure": "N", "inscribed_ball": "N"}
        n = 0

        def __call__(self, params):
            Boom.n += 1
            if Boom.n == 2:
                raise RuntimeError("step failed")
            return {"measure": 1.0}

    with pytest.raises(RuntimeError):
        run_sweep(sc, tmp_path / "out", progress=False, plots=False, step=Boom(), recorder=rec)
    assert [c[0] for c in rec.calls] == ["begin", "log", "end"]
    assert rec.calls[1][4] is None  # a step without last_state hands None
