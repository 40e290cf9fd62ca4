"""Disk cache of object wrench spaces: each mesh's OWS is built once and reused by every sweep and worker.

An entry is one ``.npz`` file holding the OWS arrays, named by a SHA-256 key
over the mesh's bytes (vertices as float64 and faces as int64, after any
scale), the torque origin (or "default") and the OWS point mode; a format
version is part of the key, so a change of layout never reads old entries.
A changed mesh, origin or mode therefore misses, and a stale entry is never
read. Entries are written to a temporary file and renamed into place, so
several workers filling the same entry at once never leave a half-written one.

The folder is ``$GRASPSIM_CACHE`` or, unset, ``~/.cache/graspsim``; the
sweep command turns the cache on with :func:`use_cache` (the measure step asks
:func:`active_cache`), plain ``graspsim run`` leaves it off.
"""

from __future__ import annotations

import hashlib
import os
import zipfile
from pathlib import Path

import numpy as np

#: Bump when the entry layout changes: old entries then simply miss.
FORMAT = 1
ARRAYS = ("origin", "points", "directions", "wrenches", "faces", "corner_vertex", "vertices", "face_vertices",
          "face_normals", "skipped_faces")


def default_cache_dir() -> Path:
    """``$GRASPSIM_CACHE`` if set, else ``~/.cache/graspsim``."""
    env = os.environ.get("GRASPSIM_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "graspsim"


def ows_key(vertices: np.ndarray, faces: np.ndarray, origin, mode: str) -> str:
    """SHA-256 hex key of a mesh OWS.

    vertices : (V, 3) float [m]; faces : (F, 3) int; origin : (3,) [m] or None (the default origin);
    mode : OWS point mode ("exact" | "centroid").
    """
    h = hashlib.sha256()
    h.update(f"graspsim-ows-v{FORMAT}|{mode}|".encode())
    h.update(np.ascontiguousarray(vertices, dtype="<f8").tobytes())
    h.update(b"|")
    h.update(np.ascontiguousarray(faces, dtype="<i8").tobytes())
    h.update(b"|origin=")
    h.update(b"default" if origin is None else np.ascontiguousarray(origin, dtype="<f8").tobytes())
    return h.hexdigest()


class OwsCache:
    """OWS entries under ``folder/ows/``; ``hits`` and ``misses`` count this object's lookups."""

    def __init__(self, folder: str | Path | None = None) -> None:
        self.folder = Path(folder) if folder is not None else default_cache_dir()
        self.hits = 0
        self.misses = 0

    def path(self, key: str) -> Path:
        return self.folder / "ows" / f"{key}.npz"

    def from_mesh(self, mesh, origin=None, points: str = "exact"):
        """The ObjectWrenchSpace of ``mesh`` (trimesh.Trimesh or path, metres), from disk when cached.

        Same arguments and result as ``ObjectWrenchSpace.from_mesh``; ``mesh`` is the entry's
        ``.mesh`` whether it came from the cache or not.
        """
        from graspsim import ObjectWrenchSpace
        from graspsim.meshio import as_trimesh

        tm = as_trimesh(mesh)
        key = ows_key(np.asarray(tm.vertices), np.asarray(tm.faces), origin, points)
        ows = self._load(key, tm)
        if ows is not None:
            self.hits += 1
            return ows
        self.misses += 1
        ows = ObjectWrenchSpace.from_mesh(tm, origin=origin, points=points)
        self._save(key, ows)
        return ows

    def _load(self, key: str, tm):
        from graspsim import ObjectWrenchSpace

        path = self.path(key)
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {name: z[name] for name in ARRAYS}
                mode, closed = str(z["mode"]), bool(z["closed"])
        except (OSError, KeyError, ValueError, zipfile.BadZipFile):
            return None  # absent or unreadable: rebuilt and rewritten
        for a in arrays.values():
            a.setflags(write=False)
        return ObjectWrenchSpace(**arrays, mode=mode, closed=closed, mesh=tm)

    def _save(self, key: str, ows) -> None:
        path = self.path(key)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{key}.{os.getpid()}.tmp.npz")
        np.savez(tmp, mode=np.array(ows.mode), closed=np.array(ows.closed),
                 **{name: np.asarray(getattr(ows, name)) for name in ARRAYS})
        os.replace(tmp, path)


_ACTIVE: OwsCache | None = None


def use_cache(folder: str | Path | None | bool = True) -> OwsCache | None:
    """Turn the process-wide OWS cache on (``True``: the default folder; a path: that folder) or off (``False``/None)."""
    global _ACTIVE
    if folder is False or folder is None:
        _ACTIVE = None
    else:
        _ACTIVE = OwsCache(None if folder is True else folder)
    return _ACTIVE


def active_cache() -> OwsCache | None:
    """The OWS cache turned on by :func:`use_cache` in this process, or None."""
    return _ACTIVE
