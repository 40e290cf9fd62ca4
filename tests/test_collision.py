"""Collision geometry that is the real surface: decomposition cache and fingertip contact accuracy."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from graspsim.meshio import as_trimesh
from graspsim.physics import decomposition as dec_mod
from graspsim.physics.collision_check import compare_tips
from graspsim.physics.decomposition import (
    Decomposition, DecompositionWarning, decomposition, load, mesh_key, save,
)
from graspsim.physics.scene import add_free_object
from graspsim.physics.settings import SimSettings
from graspsim.robot.touch import fit_touch

ROOT = Path(__file__).resolve().parents[1]
OBJECTS = ("lion", "dolphin", "boomerang", "rook")


def test_mesh_key_is_the_content():
    mesh = trimesh.creation.icosphere(2, 0.03)
    assert mesh_key(mesh) == mesh_key(mesh.copy())
    moved = mesh.copy()
    moved.vertices[0] += 1e-12
    assert mesh_key(moved) != mesh_key(mesh)
    swapped = trimesh.Trimesh(mesh.vertices, mesh.faces[::-1], process=False)
    assert mesh_key(swapped) != mesh_key(mesh)


def test_cache_is_keyed_by_content_and_never_computes_in_tests(tmp_path, monkeypatch):
    monkeypatch.setenv("GRASPSIM_CACHE", str(tmp_path))

    def no_coacd(*a, **k):
        raise AssertionError("CoACD must not run here")

    monkeypatch.setattr(dec_mod, "compute", no_coacd)
    mesh = trimesh.creation.annulus(0.01, 0.03, 0.02, sections=16)
    pieces = (np.asarray(mesh.vertices[:8], float), np.asarray(mesh.vertices[8:20], float))
    path = tmp_path / "decomposition" / f"{mesh_key(mesh)[:32]}.npz"
    save(Decomposition(mesh_key(mesh), pieces, 0.05, 1.5), path)
    back = load(path)
    assert back.key == mesh_key(mesh) and back.threshold == 0.05
    assert all(np.array_equal(a, b) for a, b in zip(back.pieces, pieces))
    found = decomposition(mesh)
    assert found.source == "cache" and len(found.pieces) == 2
    # another mesh (one vertex moved) does not find it; without computing: None and a warning
    other = mesh.copy()
    other.vertices[0] += 1e-9
    with pytest.warns(DecompositionWarning):
        assert decomposition(other, compute_missing=False) is None


@pytest.mark.parametrize("name", [f"{o}_{r}" for o in OBJECTS for r in ("fine", "coarse")])
def test_shipped_decompositions_match_the_shipped_meshes(name):
    mesh = as_trimesh(ROOT / "assets" / "objects" / f"{name}.stl")
    dec = decomposition(mesh, compute_missing=False)
    assert dec is not None and dec.source == "shipped" and dec.key == mesh_key(mesh)
    assert len(dec.pieces) >= 2 and all(p.shape[1] == 3 and len(p) >= 4 for p in dec.pieces)
    # the pieces cover the mesh: every (sampled) mesh vertex lies inside or on a piece
    from scipy.spatial import ConvexHull

    v = np.asarray(mesh.vertices)[::10]
    outside = np.min([(v @ h.equations[:, :3].T + h.equations[:, 3]).max(axis=1)
                      for h in map(ConvexHull, dec.pieces)], axis=0)
    assert outside.max() < 1e-4


def _tips_scene(mesh, centres, radius, mode, points):
    """Free spheres tip1_geom... at ``centres`` and the object (collision ``mode``, pieces
    around the touch ``points``), compiled, at rest."""
    spec = mujoco.MjSpec()
    for k, c in enumerate(centres, start=1):
        b = spec.worldbody.add_body()
        b.pos = c
        g = b.add_geom()
        g.name = f"tip{k}_geom"
        g.type = mujoco.mjtGeom.mjGEOM_SPHERE
        g.size = [radius, 0, 0]
        g.contype = 2
        g.conaffinity = 0
    used = add_free_object(spec, mesh, (np.eye(3), np.zeros(3)), 0.3, SimSettings(collision=mode), points)
    assert used == mode
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    body = m.body("object").id
    objg = [g for g in range(m.ngeom) if m.geom_bodyid[g] == body]
    tips = [m.geom(f"tip{k}_geom").id for k in range(1, len(centres) + 1)]
    if mode == "surface":  # tips see only the exact pieces (contype 8), links the decomposition
        assert all(m.geom_contype[t] == 8 for t in tips)
        assert any(m.geom_conaffinity[g] == 6 for g in objg) and any(m.geom_conaffinity[g] == 8 for g in objg)
    return m, d, body, tips, objg


def test_fingertip_contacts_are_exact_on_a_nonconvex_object():
    mesh = as_trimesh(ROOT / "assets" / "objects" / "lion_coarse.stl")
    r = 0.009
    pts, faces = trimesh.sample.sample_surface(mesh, 10, seed=7)
    fits = [fit_touch(mesh, p, mesh.face_normals[f], r) for p, f in zip(pts, faces)]
    fits = [f for f in fits if f.converged]
    assert len(fits) >= 6 and any(not f.ok for f in fits)  # some targets lie in concavities
    centres = [f.centre - 5e-5 * f.normal for f in fits]  # each tip resting, pressed in 0.05 mm
    points = np.array([f.point for f in fits])
    errors = {}
    for mode in ("surface", "hull"):
        m, d, body, tips, objg = _tips_scene(mesh, centres, r, mode, points)
        checks = compare_tips(m, d, mesh, body, tips, objg)
        assert all(c.contacts >= 1 for c in checks)
        assert all(c.gap == pytest.approx(-5e-5, abs=1e-7) for c in checks)
        errors[mode] = (max(c.depth_error for c in checks), max(c.normal_error for c in checks))
    assert errors["surface"][0] <= 1e-4 and errors["surface"][1] <= np.radians(1.0)
    assert errors["hull"][0] > 1e-3  # the hull bridges the concavities: the check can fail
