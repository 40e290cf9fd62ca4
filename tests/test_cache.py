"""The OWS disk cache: hits on the same mesh/origin/mode, misses on any change, entries equal a fresh build."""

import numpy as np
import pytest
import trimesh

from graspsim import Contact, ObjectWrenchSpace, grasp_quality
from graspsim.cache import ARRAYS, OwsCache, active_cache, default_cache_dir, ows_key, use_cache
from graspsim.errors import CacheWarning
from graspsim.scenario import parse_scenario
from graspsim.sweep.measure_step import build_ows


def box(size=(0.04, 0.03, 0.02)):
    return trimesh.creation.box(extents=size)


def assert_same_ows(a, b):
    for name in ARRAYS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.mode == b.mode and a.closed == b.closed


def test_second_lookup_hits_and_equals_a_fresh_build(tmp_path):
    cache = OwsCache(tmp_path)
    mesh = box()
    first = cache.from_mesh(mesh)
    assert (cache.hits, cache.misses) == (0, 1)
    assert len(list((tmp_path / "ows").glob("*.npz"))) == 1
    again = OwsCache(tmp_path).from_mesh(box())  # a new object, a new mesh instance, same content
    fresh = ObjectWrenchSpace.from_mesh(mesh)
    assert_same_ows(again, fresh)
    assert_same_ows(first, fresh)
    # the cached OWS answers queries like the fresh one
    p = np.array([0.02, 0.0, 0.0])
    assert again.closest(p)[0] == fresh.closest(p)[0]
    contacts = [Contact((0.02, 0, 0), (1, 0, 0), 0.5, 1.0), Contact((-0.02, 0, 0), (-1, 0, 0), 0.5, 1.0),
                Contact((0, 0.015, 0), (0, 1, 0), 0.5, 1.0)]
    assert grasp_quality(again, contacts).value == pytest.approx(grasp_quality(fresh, contacts).value, abs=1e-12)


def test_changed_mesh_origin_or_mode_misses(tmp_path):
    cache = OwsCache(tmp_path)
    cache.from_mesh(box())
    moved = box()
    v = moved.vertices.copy()
    v[0] += 1e-4
    moved.vertices = v
    cache.from_mesh(moved)
    cache.from_mesh(box(), origin=(0.001, 0.0, 0.0))
    cache.from_mesh(box(), points="centroid")
    assert (cache.hits, cache.misses) == (0, 4)
    cache.from_mesh(box(), points="centroid")
    cache.from_mesh(box(), origin=(0.001, 0.0, 0.0))
    assert (cache.hits, cache.misses) == (2, 4)
    o = cache.from_mesh(box(), origin=(0.001, 0.0, 0.0))
    assert np.allclose(o.origin, (0.001, 0.0, 0.0))


def test_key_depends_on_content_only():
    m = box()
    k = ows_key(m.vertices, m.faces, None, "exact")
    assert k == ows_key(m.vertices.copy(), m.faces.astype(np.int32), None, "exact")
    assert k != ows_key(m.vertices, m.faces[::-1], None, "exact")
    assert k != ows_key(m.vertices, m.faces, (0.0, 0.0, 0.0), "exact")
    assert k != ows_key(m.vertices, m.faces, None, "centroid")


def test_corrupt_entry_is_rebuilt(tmp_path):
    cache = OwsCache(tmp_path)
    cache.from_mesh(box())
    (entry,) = (tmp_path / "ows").glob("*.npz")
    entry.write_bytes(b"not a zip file")
    with pytest.warns(CacheWarning, match="unusable"):
        ows = cache.from_mesh(box())
    assert cache.misses == 2 and cache.hits == 0
    assert_same_ows(ows, ObjectWrenchSpace.from_mesh(box()))
    assert OwsCache(tmp_path).from_mesh(box()) is not None  # the rewritten entry reads back


def test_default_folder_follows_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("GRASPSIM_CACHE", str(tmp_path / "c"))
    assert default_cache_dir() == tmp_path / "c"
    monkeypatch.delenv("GRASPSIM_CACHE")
    assert default_cache_dir().parts[-2:] == (".cache", "graspsim")


def test_measure_step_uses_the_active_cache(tmp_path):
    path = tmp_path / "box.stl"
    box().export(path)
    sc = parse_scenario({"version": 1, "object": {"mesh": "box.stl"},
                         "contacts": [{"point": [0.02, 0.0, 0.0]}]}, source=tmp_path / "s.toml")
    try:
        cache = use_cache(tmp_path / "cache")
        assert active_cache() is cache
        a = build_ows(sc)
        b = build_ows(sc)
        assert (cache.hits, cache.misses) == (1, 1)
        assert_same_ows(a, b)
        path.write_bytes(b"")  # make sure a changed file misses: rewrite it with another box
        box((0.05, 0.03, 0.02)).export(path)
        build_ows(sc)
        assert cache.misses == 2
    finally:
        use_cache(False)
    assert active_cache() is None
