"""Convex decomposition of a non-convex object, cached by the mesh's content.

MuJoCo collides every mesh geom as its convex hull. A non-convex object is
therefore given to MuJoCo as a set of convex pieces (an approximate convex
decomposition, CoACD): the finger links and the palm then see the object's
shape rather than its hull. The pieces approximate the surface to CoACD's
concavity threshold (about a millimetre on the paper's objects, see
docs/collision.md); the fingertips do not use them, they touch exact local
pieces of the mesh (:mod:`graspsim.physics.patches`).

Lookup order for a mesh (key: sha256 of its float64 vertices and int64 faces,
:func:`mesh_key`):

1. shipped data: ``assets/objects/decomposition/*.npz`` (the four paper objects,
   fine and coarse meshes; made by ``assets/make_decomposition.py``);
2. the user cache folder: ``$GRASPSIM_CACHE/decomposition`` or
   ``~/.cache/graspsim/decomposition``;
3. computed with CoACD (tens of seconds to minutes; a :class:`DecompositionWarning`
   says so before it starts) and written to the user cache.

Without the ``coacd`` package step 3 is not possible: :func:`decomposition`
returns None with a warning and the caller falls back to the hull.
"""

from __future__ import annotations

import hashlib
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graspsim.errors import GraspsimError, GraspsimWarning

#: CoACD concavity threshold used for the shipped data and new meshes
THRESHOLD = 0.05
#: folder of the shipped decompositions in the repository (written by assets/make_decomposition.py;
#: an installed wheel ships it with the objects, see :func:`shipped_dir`)
SHIPPED = Path(__file__).resolve().parents[2] / "assets" / "objects" / "decomposition"
FORMAT = 1


class DecompositionWarning(GraspsimWarning):
    """A convex decomposition is being computed (slow), or cannot be and the hull is used."""


class DecompositionError(GraspsimError):
    """A decomposition file is unreadable or CoACD failed."""


@dataclass(frozen=True)
class Decomposition:
    """Convex pieces of one mesh.

    key : the mesh's content hash (:func:`mesh_key`). pieces : tuple of (m_k, 3) float
    arrays [mesh units], the vertices of each convex piece. threshold : CoACD's
    concavity threshold. seconds : time CoACD took. source : "shipped", "cache" or
    "computed".
    """

    key: str
    pieces: tuple[np.ndarray, ...]
    threshold: float
    seconds: float
    source: str = "computed"


def mesh_key(mesh) -> str:
    """sha256 (hex) of the mesh's vertices (float64, C order) and faces (int64)."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(np.asarray(mesh.vertices, dtype=np.float64)).tobytes())
    h.update(b"|")
    h.update(np.ascontiguousarray(np.asarray(mesh.faces, dtype=np.int64)).tobytes())
    return h.hexdigest()


def cache_dir() -> Path:
    """The user cache folder for decompositions (created on first write): ``decomposition/``
    in graspsim's cache folder (``$GRASPSIM_CACHE``, default ``~/.cache/graspsim``, as the
    OWS cache of graspsim/cache.py)."""
    from graspsim.cache import default_cache_dir

    return default_cache_dir() / "decomposition"


def save(dec: Decomposition, path: Path) -> Path:
    """Write ``dec`` to ``path`` (.npz): key, threshold, seconds, piece sizes, vertices."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    counts = np.array([len(p) for p in dec.pieces], dtype=np.int64)
    verts = np.concatenate(dec.pieces) if dec.pieces else np.zeros((0, 3))
    tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npz")  # atomic: parallel writers never mix
    np.savez_compressed(tmp, format=FORMAT, key=dec.key, threshold=dec.threshold, seconds=dec.seconds,
                        counts=counts, vertices=verts)
    os.replace(tmp, path)
    return path


def load(path: Path, source: str = "cache") -> Decomposition:
    """Read a file written by :func:`save`."""
    try:
        with np.load(path, allow_pickle=False) as z:
            counts = np.asarray(z["counts"], dtype=np.int64)
            verts = np.asarray(z["vertices"], dtype=float)
            key, thr, sec = str(z["key"]), float(z["threshold"]), float(z["seconds"])
    except Exception as exc:  # zipfile/KeyError/ValueError
        raise DecompositionError(f"cannot read the convex decomposition {path}: {exc}") from exc
    pieces = tuple(np.split(verts, np.cumsum(counts)[:-1])) if len(counts) else ()
    return Decomposition(key, pieces, thr, sec, source)


_SHIPPED_INDEX: dict[str, Path] | None = None


def shipped_dir() -> Path:
    """The shipped decompositions: ``decomposition/`` beside the built-in object meshes
    (graspsim.resources), else the repository's :data:`SHIPPED`."""
    try:
        from graspsim.resources import objects_dir

        folder = objects_dir() / "decomposition"
        if folder.is_dir():
            return folder
    except Exception:  # a broken install: no built-in data, nothing shipped
        pass
    return SHIPPED


def _shipped() -> dict[str, Path]:
    global _SHIPPED_INDEX
    if _SHIPPED_INDEX is None:
        index = {}
        folder = shipped_dir()
        for f in sorted(folder.glob("*.npz")) if folder.is_dir() else ():
            try:
                with np.load(f, allow_pickle=False) as z:
                    index[str(z["key"])] = f
            except Exception:
                continue
        _SHIPPED_INDEX = index
    return _SHIPPED_INDEX


def compute(mesh, threshold: float = THRESHOLD, seed: int = 0) -> Decomposition:
    """Run CoACD on ``mesh`` (trimesh.Trimesh). Needs the ``coacd`` package."""
    try:
        import coacd
    except ImportError as exc:
        raise DecompositionError(
            "computing a convex decomposition needs the 'coacd' package: pip install coacd "
            "(or pip install 'graspsim[decomposition]')"
        ) from exc
    coacd.set_log_level("error")
    t0 = time.perf_counter()
    m = coacd.Mesh(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64))
    try:
        parts = coacd.run_coacd(m, threshold=float(threshold), seed=int(seed))
    except Exception as exc:
        raise DecompositionError(f"CoACD failed on this mesh: {exc}") from exc
    pieces = tuple(np.asarray(v, float) for v, _ in parts if len(v) >= 4)
    return Decomposition(mesh_key(mesh), pieces, float(threshold), time.perf_counter() - t0, "computed")


def decomposition(mesh, *, compute_missing: bool = True, threshold: float = THRESHOLD) -> Decomposition | None:
    """The convex pieces of ``mesh``: shipped, cached, or computed and cached (see module
    docstring). Returns None (with a :class:`DecompositionWarning`) when none is stored
    and CoACD is not installed or ``compute_missing`` is False."""
    key = mesh_key(mesh)
    shipped = _shipped().get(key)
    if shipped is not None:
        return load(shipped, "shipped")
    cached = cache_dir() / f"{key[:32]}.npz"
    if cached.is_file():
        dec = load(cached, "cache")
        if dec.key == key:
            return dec
    try:
        import coacd  # noqa: F401
    except ImportError:
        compute_missing = False
    if not compute_missing:
        warnings.warn(
            "no convex decomposition stored for this non-convex mesh and CoACD is not available "
            "(pip install coacd): finger links and palm collide with its convex hull "
            "(fingertips still touch the exact surface); see docs/collision.md",
            DecompositionWarning, stacklevel=2,
        )
        return None
    warnings.warn(
        f"computing a convex decomposition of this mesh ({len(mesh.faces)} faces) with CoACD: "
        f"this takes tens of seconds to a few minutes, once; cached in {cached.parent}",
        DecompositionWarning, stacklevel=2,
    )
    dec = compute(mesh, threshold)
    save(dec, cached)
    return dec
