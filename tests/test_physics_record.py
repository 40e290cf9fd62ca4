"""`graspsim validate` records the checked grasps for the rerun viewer."""

import pytest

from graspsim.cli import main
from test_record import chunks, rerun_cli, short_fig15, verify


def test_validate_writes_a_recording_of_the_checked_grasps(tmp_path):
    rerun_cli()
    pytest.importorskip("mujoco")
    scenario = short_fig15(tmp_path, 0.09, 0.08, 2)
    out = tmp_path / "val"
    assert main(["validate", str(scenario), "--out", str(out), "--every", "2", "--edges", "16"]) == 0
    rrd = out / "validate.rrd"
    assert rrd.exists() and verify(rrd).returncode == 0
    t = chunks(rrd)
    assert t["/world/object/mesh"]["Mesh3D:vertex_colors"] == 1  # one checked step (every 2nd of 2)
    assert any(e.startswith("/world/robot/") for e in t)
    assert (out / "validate.csv").exists() and (out / "validate.json").exists()
