"""Physical check (graspsim.physics): settle-and-push harness, breaking push, scenes, LP."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from grasps import physics_box, physics_contacts

from graspsim import ObjectWrenchSpace, grasp_quality
from graspsim.errors import InvalidInputError
from graspsim.physics import SimSettings, breaking_push, point_finger_scene, push, settle
from graspsim.physics.patches import surface_patches
from graspsim.physics.torque_bound import resist
from graspsim.physics.validate import summarise

MU = 0.5


def _box():
    return physics_box()


def _contacts():
    return physics_contacts(MU)


# the servo point fingers of docs/physics.md
SETTINGS = SimSettings(controller="servo", kp=2000.0, kv=20.0, density=200.0)


@pytest.fixture(scope="module")
def box_case():
    box, cs = _box(), _contacts()
    q = grasp_quality(ObjectWrenchSpace.from_mesh(box), cs, edges=64)
    sim = point_finger_scene(box, cs, SETTINGS)
    st = settle(sim, SETTINGS)
    return box, cs, q, sim, st


def test_box_is_force_closure_and_mass(box_case):
    box, _, q, sim, st = box_case
    assert q.force_closure and q.value > 0
    assert sim.info["mass"] == pytest.approx(200.0 * 1e-3, rel=1e-9)  # density x volume
    assert st.speed < 1e-4  # settled
    assert st.penetration < 1e-3  # stiff contacts: under 1 mm


def test_settled_forces_balance_and_respect_limits(box_case):
    *_, st = box_case
    f = st.contact_forces
    assert np.all(f <= 1.0 + 1e-3)  # servo force range = F_i
    assert f[0] == pytest.approx(f[1] + f[2], rel=1e-2)  # equilibrium along x with gravity off


def test_harness_holds_a_small_push_and_slips_a_large_one(box_case):
    _, _, q, sim, st = box_case
    u = q.fatal.force / q.value
    small = push(sim, st, q.fatal.point, u, 0.5 * q.value, SETTINGS)
    large = push(sim, st, q.fatal.point, u, 1.5 * q.value, SETTINGS)
    assert small.held and small.displacement < 1e-4
    assert not large.held and large.displacement > 1e-3


def test_breaking_push_within_15_percent_of_M(box_case):
    _, _, q, sim, st = box_case
    res = breaking_push(sim, st, q.fatal.point, q.fatal.force, q.value, SETTINGS, tol=0.05)
    assert res.monotone
    assert res.k_hold < res.k_slip
    assert abs(res.ratio - 1.0) < 0.15


def test_push_along_squeeze_axis_needs_no_friction(box_case):
    # pushing finger 1's face centre straight in: fingers 2 and 3 can take up to 2 N
    _, _, _, sim, st = box_case
    out = push(sim, st, np.array([0.0, 0.05, 0.05]), np.array([1.0, 0.0, 0.0]), 0.4, SETTINGS)
    assert out.held


def test_normal_lp_reproduces_M_at_the_fatal_spot(box_case):
    _, cs, q, *_ = box_case
    rho = resist(cs, q.fatal.point, q.fatal.force / q.value, edges=64)
    assert rho == pytest.approx(q.value, rel=1e-6)


def test_torque_bounds_can_only_lower_rho(box_case):
    _, cs, q, *_ = box_case
    u = q.fatal.force / q.value
    # slide-joint fingers along -n: J = n n^T, torque = force along the axis, limits +-F_i
    jac = [np.outer(c.normal, c.normal) for c in cs]
    low = [np.full(3, -c.max_force) for c in cs]
    high = [np.full(3, c.max_force) for c in cs]
    both = resist(cs, q.fatal.point, u, edges=64, jacobians=jac, torque_low=low, torque_high=high)
    assert both <= q.value * (1 + 1e-9)
    tight = [0.5 * h for h in high]
    assert resist(cs, q.fatal.point, u, edges=64, jacobians=jac, torque_low=[-t for t in tight],
                  torque_high=tight) < both


def test_patches_stay_near_their_contact():
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.04)
    p = np.array([0.0, 0.0, 0.04])
    (patch,) = surface_patches(sphere, [p], 0.01)
    assert len(patch) > 4
    assert np.max(np.linalg.norm(patch - p, axis=1)) < 0.01 + 0.01  # face within radius + its size


def test_settings_reject_bad_values():
    with pytest.raises(InvalidInputError):
        SimSettings(timestep=0.0)
    with pytest.raises(InvalidInputError):
        SimSettings(collision="sdf")


def test_summarise_counts_agreement():
    rows = [
        {"force_closure": True, "ratio": 1.0, "held_0.9": True, "slipped_1.1": True},
        {"force_closure": True, "ratio": 0.6, "held_0.9": False, "slipped_1.1": True},
        {"force_closure": False},
    ]
    s = summarise(rows)
    assert s["force_closure_steps"] == 2 and s["agree_0.9_1.1"] == 1
    assert s["share_agree"] == 0.5 and s["median_ratio"] == pytest.approx(0.8)
