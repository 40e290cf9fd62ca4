"""Deterministic binary STL writer (fixed header, float32 normals and corners)."""

from __future__ import annotations

import numpy as np

_RECORD = np.dtype([("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attr", "<u2")])


def stl_bytes(vertices: np.ndarray, faces: np.ndarray, header: str) -> bytes:
    """Binary STL of ``vertices (n, 3) float [m]`` and ``faces (m, 3) int``.

    ``header`` (ASCII, at most 80 characters, must not start with "solid") fills
    the 80-byte header, padded with spaces: no time stamp, so equal meshes give
    equal bytes.
    """
    text = header.encode("ascii")
    if len(text) > 80 or text.lower().startswith(b"solid"):
        raise ValueError("STL header must be ASCII, at most 80 bytes and not start with 'solid'")
    tri = np.asarray(vertices, np.float64)[np.asarray(faces)]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, length, out=np.zeros_like(n), where=length > 0)
    rec = np.zeros(len(tri), _RECORD)
    rec["normal"] = n
    rec["corners"] = tri
    return text.ljust(80, b" ") + np.uint32(len(tri)).tobytes() + rec.tobytes()
