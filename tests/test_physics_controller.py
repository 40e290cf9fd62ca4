"""The force-optimal finger controller (graspsim.physics.controller) and the strict hold test."""

from __future__ import annotations

import csv
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from grasps import physics_box, physics_contacts

from graspsim import ObjectWrenchSpace, grasp_quality
from graspsim.cli import main
from graspsim.errors import InvalidInputError
from graspsim.physics import SimSettings, point_finger_scene, push, settle
from graspsim.physics.check import applicable_reference, gravity_wrench
from graspsim.physics.controller import facet_normals, solve_forces
from graspsim.physics.harness import settle_status
from graspsim.physics.search import resolving_hold
from graspsim.physics.torque_bound import resist

MU = 0.5
SCEN = Path(__file__).resolve().parents[1] / "scenarios"


def _box():
    return physics_box()


def _contacts():
    return physics_contacts(MU)


@pytest.fixture(scope="module")
def fatal():
    box, cs = _box(), _contacts()
    q = grasp_quality(ObjectWrenchSpace.from_mesh(box), cs, edges=32)
    return cs, q, box.center_mass


def _push_wrench(point, u, force, com):
    f = force * np.asarray(u, float)
    return np.concatenate([f, np.cross(np.asarray(point) - com, f)])


def _solve(cs, w, com, limit=10.0):
    # Cartesian fingers (J = I): joint torques are the force components, limits +-limit
    n = len(cs)
    return solve_forces([c.point for c in cs], [c.normal for c in cs], com, w, MU, [c.max_force for c in cs],
                        [np.eye(3)] * n, [np.full(3, -limit)] * n, [np.full(3, limit)] * n, edges=32)


def test_qp_forces_balance_the_wrench_inside_every_bound(fatal):
    cs, q, com = fatal
    u = q.fatal.force / q.value
    w = _push_wrench(q.fatal.point, u, 0.9 * q.value, com)
    forces, margin, balanced = _solve(cs, w, com, limit=1.0)
    assert balanced and margin > 0
    total = np.zeros(6)
    for c, f in zip(cs, forces):
        total += np.concatenate([f, np.cross(np.asarray(c.point) - com, f)])
    np.testing.assert_allclose(total, -w, atol=1e-6)              # the fingers cancel the push
    for c, f in zip(cs, forces):
        n = np.asarray(c.normal, float)
        normal = -n @ f
        assert -1e-9 <= normal <= c.max_force + 1e-6              # eq. 10 normal bound
        facets = facet_normals(n, 32) @ f                         # inscribed 32-facet pyramid
        assert np.all(facets <= MU * np.cos(np.pi / 32) * normal - margin + 1e-6)
        assert np.all(np.abs(f) <= 1.0 + 1e-6)                    # torque limits (J = I)


def test_qp_margin_vanishes_at_M(fatal):
    # the controller's pyramid is the measure's: its margin changes sign at the push M
    cs, q, com = fatal
    u = q.fatal.force / q.value
    assert resist(cs, q.fatal.point, u, edges=32) == pytest.approx(q.value, rel=1e-6)
    margins = [_solve(cs, _push_wrench(q.fatal.point, u, k * q.value, com), com)[1] for k in (0.0, 0.98, 1.02)]
    assert margins[0] > margins[1] > 0 > margins[2]


def test_qp_gives_best_effort_when_the_bounds_cannot_balance(fatal):
    cs, q, com = fatal
    # 5 N along +x at the centre: only fingers 2 and 3 push along -x, with 1 N each at most
    w = _push_wrench(com, [1.0, 0.0, 0.0], 5.0, com)
    forces, margin, balanced = _solve(cs, w, com)
    assert not balanced and margin == 0.0
    normal = [-np.asarray(c.normal) @ f for c, f in zip(cs, forces)]
    assert normal[1] == pytest.approx(1.0, abs=1e-6) and normal[2] == pytest.approx(1.0, abs=1e-6)
    assert normal[0] == pytest.approx(0.0, abs=1e-6)  # closest to balance: finger 1 lets go
    for c, f in zip(cs, forces):
        n = np.asarray(c.normal, float)
        assert np.all(facet_normals(n, 32) @ f <= MU * np.cos(np.pi / 32) * (-n @ f) + 1e-6)  # inside the cone


def test_point_fingers_with_the_force_controller_hold_09_and_break_11(fatal):
    cs, q, _ = fatal
    s = SimSettings(density=200.0)
    sim = point_finger_scene(_box(), cs, s)
    assert sim.controller == "force" and len(sim.fingers) == 3
    st = settle(sim, s)
    assert st.ok, st.status
    u = q.fatal.force / q.value
    assert push(sim, st, q.fatal.point, u, 0.9 * q.value, s).held
    assert not push(sim, st, q.fatal.point, u, 1.1 * q.value, s).held


def test_strict_hold_test_flags_a_slip_that_regrips():
    # servo point fingers squeeze the box (friction 0.5 x 2 N); a 2 N push along +y slides it
    # until a stop 1 mm away catches it during the ramp: the old test calls that held
    s = SimSettings(controller="servo", kp=2000.0, kv=20.0, density=200.0)
    stop = ((0.05, 0.1 + 0.001 + 0.005, 0.05), (0.2, 0.005, 0.2))
    sim = point_finger_scene(_box(), _contacts(), s, stops=[stop])
    st = settle(sim, s)
    out = push(sim, st, np.array([0.05, 0.05, 0.05]), np.array([0.0, 1.0, 0.0]), 2.0, s)
    assert 0.9e-3 < out.max_displacement < 1.3e-3          # slid about 1 mm ...
    assert out.drift < s.slip_distance                     # ... then held still during the hold
    assert out.held_lenient and not out.held_strict and not out.held
    old = push(sim, st, np.array([0.05, 0.05, 0.05]), np.array([0.0, 1.0, 0.0]), 2.0, s.with_(hold_test="hold"))
    assert old.held


def test_settings_reject_unknown_controllers():
    with pytest.raises(InvalidInputError):
        SimSettings(controller="pid")
    with pytest.raises(InvalidInputError):
        SimSettings(hold_test="end")
    with pytest.raises(InvalidInputError):
        SimSettings(object_damping=(5.0,))


def _short_fig15(tmp_path: Path) -> Path:
    shutil.copy(SCEN / "fig15_box.obj", tmp_path / "fig15_box.obj")
    sweep = 'parameters = [{ name = "gap", start = 0.09, stop = 0.09, steps = 1 }]'
    text = re.sub(r"(?m)^parameters = \[.*$", sweep, (SCEN / "fig15_finger_config.toml").read_text())
    path = tmp_path / "fig15.toml"
    path.write_text(text)
    return path


def test_cli_controller_options(tmp_path, capsys):
    scen = _short_fig15(tmp_path)
    out = tmp_path / "both"
    assert main(["validate", str(scen), "--out", str(out), "--controller", "both", "--no-rrd", "--edges", "16"]) == 0
    (row,) = list(csv.DictReader((out / "validate.csv").open()))
    assert row["controller"] == "force+servo" and row["bound"] in ("M", "torque")
    assert row["force_settle"] == "ok" and float(row["force_ratio"]) > 0 and float(row["servo_ratio"]) > 0
    summary = json.loads((out / "validate.json").read_text())
    assert set(summary["controllers"]) == {"force", "servo"}
    assert "known to the controller" in summary["assumptions"]["force"]
    assert "N s/m" in summary["assumptions"]["force"]
    assert main(["validate", str(scen), "--out", str(tmp_path / "servo"), "--controller", "servo", "--no-rrd",
                 "--edges", "16"]) == 0
    (row,) = list(csv.DictReader((tmp_path / "servo" / "validate.csv").open()))
    assert row["controller"] == "servo" and "ratio" in row and "force_ratio" not in row
    with pytest.raises(SystemExit) as exc:
        main(["validate", str(scen), "--out", str(tmp_path / "x"), "--controller", "pid"])
    assert exc.value.code == 2


def test_reference_is_the_torque_bound_only_where_it_binds():
    assert applicable_reference(1.0, 0.91, 0.01) == ("torque", 0.91)
    assert applicable_reference(1.0, 0.995, 0.01) == ("M", 1.0)
    assert applicable_reference(1.0, float("nan"), 0.01) == ("M", 1.0)


def test_settle_status_names_what_went_wrong():
    assert settle_status(0.0, 0.0, np.array([1.0, 2.0, 3.0])) == "ok"
    why = settle_status(0.05, 0.02, np.array([1.0, 0.0, 3.0]))
    assert "finger 2 not touching" in why and "moved 20.0 mm" in why and "still moving" in why


def test_hold_is_long_enough_to_see_a_small_unbalance():
    s = SimSettings()
    assert resolving_hold(0.144, 1.35, s) == s.hold_s               # heavy push: the default hold
    t = resolving_hold(0.072, 0.017, s)                              # 17 mN on 72 g
    assert s.hold_s < t <= s.max_hold_s
    # an unbalanced 5 % of the push moves the free object by 4 x slip_distance in that time
    assert 0.5 * 0.05 * 0.017 / 0.072 * t * t == pytest.approx(4 * s.slip_distance, rel=1e-6)
    assert resolving_hold(0.072, 0.017, s.with_(resolution=0.0)) == s.hold_s


def test_gravity_reference_shifts_the_lp_by_the_weight(fatal):
    cs, q, com = fatal
    u = q.fatal.force / q.value
    p = np.asarray(q.fatal.point, float)
    z = np.concatenate([u, np.cross(p, u)])
    # a constant wrench along the push's own wrench uses up that much of it
    assert resist(cs, p, u, edges=32, offset=0.3 * q.value * z) == pytest.approx(0.7 * q.value, rel=1e-6)
    box = _box()
    w = gravity_wrench(box, 200.0, np.eye(3))
    np.testing.assert_allclose(w[:3], [0.0, 0.0, -9.81 * 0.2])          # 0.2 kg box
    np.testing.assert_allclose(w[3:], np.cross(box.center_mass, w[:3]))
    assert applicable_reference(1.0, 0.9, 0.01, rho_gravity=0.95) == ("torque+gravity", 0.9)
    assert applicable_reference(1.0, 0.95, 0.01, rho_gravity=0.95) == ("gravity", 0.95)
