"""`graspsim validate` records the checked grasps for the rerun viewer."""

import re
import shutil

import pytest

from graspsim.cli import main
from test_record import SCEN, chunks, rerun_cli, verify


def test_validate_writes_a_recording_of_the_checked_grasps(tmp_path):
    rerun_cli()
    pytest.importorskip("mujoco")
    shutil.copy(SCEN / "fig15_box.obj", tmp_path / "fig15_box.obj")
    text = re.sub(r"(?m)^parameters = \[.*$", 'parameters = [{ name = "gap", start = 0.09, stop = 0.08, steps = 2 }]',
                  (SCEN / "fig15_finger_config.toml").read_text())
    (tmp_path / "fig15.toml").write_text(text)
    out = tmp_path / "val"
    assert main(["validate", str(tmp_path / "fig15.toml"), "--out", str(out), "--every", "2", "--edges", "16"]) == 0
    rrd = out / "validate.rrd"
    assert rrd.exists() and verify(rrd).returncode == 0
    t = chunks(rrd)
    assert t["/world/object/mesh"]["Mesh3D:vertex_colors"] == 1  # one checked step (every 2nd of 2)
    assert any(e.startswith("/world/robot/") for e in t)
    assert (out / "validate.csv").exists() and (out / "validate.json").exists()
