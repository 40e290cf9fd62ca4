"""The committed built-in objects: closed, oriented, hand-sized, on budget, reproducible."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

ROOT = Path(__file__).resolve().parent.parent
ASSETS = ROOT / "assets"
sys.path.insert(0, str(ASSETS))

import make_objects  # noqa: E402
from meshgen.qem import decimate  # noqa: E402

NAMES = ("dolphin", "rook", "boomerang", "lion")


def _raw(path: Path) -> trimesh.Trimesh:
    """The STL as stored, merged only on identical coordinates (no repair)."""
    mesh = trimesh.load(str(path), force="mesh", process=False)
    mesh.merge_vertices()
    return mesh


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("resolution, lo, hi", [("coarse", 900, 1100), ("fine", 10000, 20000)])
def test_committed_mesh_is_valid(name, resolution, lo, hi):
    mesh = _raw(ASSETS / "objects" / f"{name}_{resolution}.stl")
    assert lo <= len(mesh.faces) <= hi
    assert mesh.is_watertight
    assert mesh.is_winding_consistent
    assert mesh.volume > 0
    assert mesh.euler_number == 2  # one closed surface without handles
    assert 0.06 <= mesh.extents.max() <= 0.20  # metres
    # no face repeats a vertex and no face has zero area
    assert np.all(mesh.area_faces > 0)


def test_total_size_is_modest():
    total = sum(p.stat().st_size for p in (ASSETS / "objects").glob("*.stl"))
    assert total < 4_000_000


def _same_object(path: Path, committed: Path) -> None:
    """The regenerated mesh is the committed one: byte for byte where numpy computes the signed
    distances with the same bits as on the machine that made them; elsewhere (numpy's sin/cos
    kernels differ in the last bits between CPUs: libm's, AVX2's, AVX-512's, and not by the flags
    alone: one AVX-512 CPU gave the committed bits, another did not; the decimation follows every
    bit) the same surface, decimated the same way: equal face count, volume within 0.1 %, every
    vertex of each within 1 % of the size of the other's surface."""
    if path.read_bytes() == committed.read_bytes():
        return
    import graspsim as g

    a, b = _raw(path), _raw(committed)
    assert len(a.faces) == len(b.faces)
    assert a.volume == pytest.approx(b.volume, rel=1e-3)
    size = b.extents.max()
    for x, y in ((a, b), (b, a)):
        assert g.ObjectWrenchSpace.from_mesh(y).closest_many(x.vertices)[2].max() <= 0.01 * size


@pytest.mark.parametrize("name", NAMES)
def test_coarse_meshes_reproduce(name, tmp_path):
    path = make_objects.write_object(name, "coarse", tmp_path)
    _same_object(path, ASSETS / "objects" / path.name)


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_fine_meshes_reproduce(name, tmp_path):
    path = make_objects.write_object(name, "fine", tmp_path)
    _same_object(path, ASSETS / "objects" / path.name)


def test_the_reproduction_check_can_fail(tmp_path):
    # a model that moved by 2 % of its size is not the committed object, on any machine
    path = make_objects.write_object("rook", "coarse", tmp_path)
    mesh = _raw(path)
    mesh.apply_scale(1.02)
    moved = tmp_path / "moved.stl"
    mesh.export(str(moved))
    with pytest.raises(AssertionError):
        _same_object(moved, ASSETS / "objects" / path.name)


def test_decimation_keeps_a_sphere_closed_and_round():
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.05)  # 5120 faces
    v, f = decimate(sphere.vertices, sphere.faces, 500)
    out = trimesh.Trimesh(v, f, process=False)
    assert len(f) == 500
    assert out.is_watertight and out.is_winding_consistent and out.volume > 0
    r = np.linalg.norm(v, axis=1)
    assert np.all(np.abs(r - 0.05) < 0.002)  # vertices stay near the sphere
    assert out.volume == pytest.approx(4 / 3 * np.pi * 0.05**3, rel=0.05)
