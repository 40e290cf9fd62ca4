"""The one place graspsim reads mesh files (with trimesh)."""

from __future__ import annotations

import os
from pathlib import Path

from graspsim.errors import InvalidMeshError


def read_mesh(source: str | os.PathLike, *, process: bool = True):
    """A ``trimesh.Trimesh`` from any triangle-mesh file trimesh reads, or a clear
    :class:`InvalidMeshError` (missing, empty, unreadable, no triangles).

    process : let trimesh merge duplicate vertices and drop degenerate faces on load.
    """
    import trimesh

    path = Path(source)
    if not path.is_file():
        raise InvalidMeshError(f"mesh file {str(path)!r} not found: it does not exist or is not a file")
    if path.stat().st_size == 0:
        raise InvalidMeshError(f"mesh file {str(path)!r} is empty")
    try:
        loaded = trimesh.load(str(path), force="mesh", process=process)
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise InvalidMeshError(
            f"cannot read mesh file {str(path)!r} ({type(exc).__name__}: {exc}); "
            "accepted: a triangle mesh file trimesh reads (STL, OBJ, PLY, OFF, GLB, ...)"
        ) from exc
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise InvalidMeshError(f"mesh file {str(path)!r} holds no triangle mesh (got {type(loaded).__name__})")
    return loaded


def as_trimesh(mesh):
    """A ``trimesh.Trimesh`` from a Trimesh or a path to any format trimesh reads."""
    import trimesh

    if isinstance(mesh, trimesh.Trimesh):
        return mesh
    if isinstance(mesh, (str, os.PathLike)):
        return read_mesh(mesh)
    raise InvalidMeshError(
        f"mesh must be a trimesh.Trimesh or a path to a mesh file, got {type(mesh).__name__}"
    )
