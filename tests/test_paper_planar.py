"""The planar replay (paper section 4.1) through ``graspsim paper``: the figures' claims asserted on the numbers."""

import json

import numpy as np
import pytest

from graspsim.cli import main
from graspsim.scenario import load_scenario
from graspsim.paper import load_experiments
from graspsim.paper.planar import SCALES, zero_crossing
from graspsim.resources import scenarios_dir
from graspsim.sweep.plots import read_csv

SCENARIOS_DIR = scenarios_dir()

TOL = 1e-9


@pytest.fixture(scope="module")
def replay(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper") / "out"
    assert main(["paper", "--out", str(out), "--no-progress", "--no-rrd"]) == 0  # recordings: test_paper_replay.py
    return out


def run(replay, file):
    return read_csv(replay / "runs" / load_scenario(SCENARIOS_DIR / file).name / "results.csv")


def first_zero(y):
    return int(np.flatnonzero(y <= TOL)[0])


def test_replay_writes_every_figure_and_a_summary(replay, capsys):
    summary = json.loads((replay / "paper.json").read_text())
    assert summary["status"] == "complete"
    assert {"fig7", "fig8", "fig9", "fig10"} <= set(summary["experiments"]) == set(load_experiments())
    for exp in summary["experiments"].values():
        for fig in exp["figures"]:
            assert (replay / fig).stat().st_size > 5000
    assert main(["paper", "--out", str(replay), "--no-progress"]) == 2  # no silent mixing
    assert "--force" in capsys.readouterr().err


def test_fig8_zero_crossings_agree_and_sit_where_friction_says(replay):
    sc = load_scenario(SCENARIOS_DIR / "planar_c.toml")
    expected = sc.contacts[0].friction * sc.object.params["thickness"]  # edge of the friction cones [m]
    for file in ("planar_c.toml", "planar_half_c.toml"):
        d = run(replay, file)
        assert first_zero(d["measure"]) == first_zero(d["inscribed_ball"])
        assert zero_crossing(d["offset"], d["measure"]) == pytest.approx(expected, abs=1e-9)
        assert zero_crossing(d["offset"], d["inscribed_ball"]) == pytest.approx(expected, abs=1e-9)
        assert np.all((d["measure"] > TOL) == (d["force_closure"] == 1))


def test_fig8_ball_is_blind_to_the_shape_but_m_is_not(replay):
    c, h = run(replay, "planar_c.toml"), run(replay, "planar_half_c.toml")
    assert np.allclose(c["inscribed_ball"], h["inscribed_ball"], rtol=0, atol=1e-12)
    fc = c["force_closure"] == 1
    assert fc.sum() >= 10
    assert np.all(c["measure"][fc] < h["measure"][fc] - 1e-3)  # the C resists less (paper)
    # slopes differ on the two sides of the force-closure boundary
    x, m = c["offset"], c["measure"]
    pos, neg = m > TOL, m < -TOL
    s_pos, s_neg = np.polyfit(x[pos], m[pos], 1)[0], np.polyfit(x[neg], m[neg], 1)[0]
    assert s_pos < 0 and s_neg < 0 and abs(s_pos - s_neg) > 0.1 * abs(s_pos)


def test_fig9_m_ignores_the_origin_the_ball_does_not(replay):
    a, b = run(replay, "planar_c.toml"), run(replay, "planar_c_origin.toml")
    assert np.allclose(a["offset"], b["offset"])
    assert np.max(np.abs(a["measure"] - b["measure"])) <= TOL * np.max(np.abs(a["measure"]))
    assert abs(a["inscribed_ball"][0] - b["inscribed_ball"][0]) > 0.1 * a["inscribed_ball"][0]


def test_fig10_scaled_grasps_collapse_on_the_normalised_offset(replay):
    base = run(replay, "planar_c.toml")
    peak = np.max(np.abs(base["measure"]))
    curves = {}
    for s, file, file_force in SCALES:
        d, f = run(replay, file), run(replay, file_force)
        assert np.allclose(d["offset"], s * base["offset"])
        assert np.max(np.abs(d["measure"] - base["measure"])) <= TOL * peak  # same M at similar grasps
        assert np.max(np.abs(f["measure"] - s * base["measure"])) <= TOL * s * peak  # M scales with forces
        curves[s] = d
    # against the raw offset they do not coincide: the normalisation is what collapses them
    at = 0.003
    small, large = (np.interp(at, curves[s]["offset"], curves[s]["measure"]) for s in (0.5, 2.0))
    assert abs(small - large) > 0.01
