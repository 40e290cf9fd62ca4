"""The one place graspsim reads meshes with trimesh."""

from __future__ import annotations

import os
from pathlib import Path

from graspsim.errors import InvalidMeshError


def as_trimesh(mesh):
    """A ``trimesh.Trimesh`` from a Trimesh or a path to any format trimesh reads."""
    import trimesh

    if isinstance(mesh, trimesh.Trimesh):
        return mesh
    if isinstance(mesh, (str, os.PathLike)):
        path = Path(mesh)
        if not path.is_file():
            raise InvalidMeshError(f"mesh file not found: {path}")
        try:
            loaded = trimesh.load(path, force="mesh", process=True)
        except Exception as exc:  # trimesh raises many types for unreadable files
            raise InvalidMeshError(f"cannot read mesh {path}: {exc}") from exc
        if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
            raise InvalidMeshError(f"mesh file {path} holds no triangles")
        return loaded
    raise InvalidMeshError(
        f"mesh must be a trimesh.Trimesh or a path to a mesh file, got {type(mesh).__name__}"
    )
