"""Disk cache of object wrench spaces: each mesh's OWS is built once and reused by every sweep and worker.

An entry is one ``.npz`` file under ``FOLDER/ows/``, named by a SHA-256 key
over the mesh's bytes (vertices as float64 and faces as int64, after any
scale), the torque origin (or "default"), the OWS point mode and the
*producer*: the cache format, graspsim's version and a hash of the source of
the modules that build an OWS. A changed mesh, origin, mode or OWS code
therefore misses, and a stale entry is never read.

Integrity. Each entry holds, besides the OWS arrays, the key it was written
for and a SHA-256 checksum over every array (name, dtype, shape, bytes).
Before an entry is used it is checked: a regular non-empty file, a readable
npz with every array, the key of the lookup (not an entry copied from another
mesh), the checksum, consistent shapes, finite numbers, and wrenches and
directions equal to those recomputed from its points, normals and origin. An
entry failing any check (0 bytes, truncated, tampered, foreign, a directory in
its place) is rebuilt, rewritten and reported once with a
:class:`~graspsim.errors.CacheWarning`.

Writing. An entry is written to a temporary file in the same folder and
renamed into place (``os.replace``), so a reader never sees half an entry and
workers filling the same entry at once are safe; the temporary file is removed
if anything fails. A folder that cannot be written (read-only, a file in its
place, a full disk) is reported once with a CacheWarning and the cache then
only reads: the sweep goes on with OWSs built afresh.

The folder is ``$GRASPSIM_CACHE`` or, unset, ``~/.cache/graspsim``; the
sweep command turns the cache on with :func:`use_cache` (the measure step asks
:func:`active_cache`), plain ``graspsim run`` leaves it off.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import time
import warnings
import zipfile
from pathlib import Path

import numpy as np

from graspsim.errors import CacheWarning

#: Bump when the entry layout changes: old entries then simply miss.
FORMAT = 2
ARRAYS = ("origin", "points", "directions", "wrenches", "faces", "corner_vertex", "vertices", "face_vertices",
          "face_normals", "skipped_faces")
#: Modules whose source decides an OWS's numbers: a change of any of them changes the key.
PRODUCER_MODULES = ("graspsim.measure.ows", "graspsim.measure.wrench", "graspsim.measure.tolerances",
                    "graspsim.measure.geometry", "graspsim.meshio")
#: Temporary files older than this [s] are left-overs of a killed writer and are removed.
STALE_TMP_S = 3600.0

_PRODUCER: str | None = None


def default_cache_dir() -> Path:
    """``$GRASPSIM_CACHE`` if set, else ``~/.cache/graspsim``."""
    env = os.environ.get("GRASPSIM_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "graspsim"


def producer() -> str:
    """What builds the entries: cache format, graspsim version and a hash of the OWS modules' source."""
    global _PRODUCER
    if _PRODUCER is None:
        import importlib.util

        from graspsim import __version__

        h = hashlib.sha256()
        for name in PRODUCER_MODULES:
            spec = importlib.util.find_spec(name)
            origin = getattr(spec, "origin", None) if spec is not None else None
            try:
                h.update(Path(origin).read_bytes() if origin else name.encode())
            except OSError:
                h.update(name.encode())
        _PRODUCER = f"graspsim-ows-v{FORMAT} graspsim {__version__} code {h.hexdigest()[:16]}"
    return _PRODUCER


def ows_key(vertices: np.ndarray, faces: np.ndarray, origin, mode: str) -> str:
    """SHA-256 hex key of a mesh OWS.

    vertices : (V, 3) float [m]; faces : (F, 3) int; origin : (3,) [m] or None (the default origin);
    mode : OWS point mode ("exact" | "centroid").
    """
    h = hashlib.sha256()
    h.update(f"{producer()}|{mode}|".encode())
    h.update(np.ascontiguousarray(vertices, dtype="<f8").tobytes())
    h.update(b"|")
    h.update(np.ascontiguousarray(faces, dtype="<i8").tobytes())
    h.update(b"|origin=")
    h.update(b"default" if origin is None else np.ascontiguousarray(origin, dtype="<f8").tobytes())
    return h.hexdigest()


def checksum(arrays: dict[str, np.ndarray], mode: str, closed: bool) -> str:
    """SHA-256 hex over every array (name, dtype, shape, bytes in C order), the mode and ``closed``."""
    h = hashlib.sha256(f"graspsim-ows-entry|{mode}|{bool(closed)}".encode())
    for name in ARRAYS:
        a = np.ascontiguousarray(arrays[name])
        h.update(f"|{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


class DamagedEntry(Exception):
    """Internal: why an entry on disk cannot be used."""


class OwsCache:
    """OWS entries under ``folder/ows/``.

    ``hits`` and ``misses`` count this object's lookups, ``rebuilt`` the damaged entries replaced.
    writable : False to only read (no entry is written); None (default) to find out on the first write.
    report_damaged : warn about damaged entries (a sweep's workers of a read-only cache leave that to the
        main process, which met every entry first).
    """

    def __init__(self, folder: str | Path | None = None, *, writable: bool | None = None,
                 report_damaged: bool = True) -> None:
        self.folder = Path(folder) if folder is not None else default_cache_dir()
        self.hits = 0
        self.misses = 0
        self.rebuilt = 0
        self.writable = writable
        self.report_damaged = report_damaged
        self._reported: set[str] = set()

    def path(self, key: str) -> Path:
        return self.folder / "ows" / f"{key}.npz"

    # ------------------------------------------------------------------ warnings
    def _warn(self, what: str, message: str) -> None:
        if what in self._reported:
            return
        self._reported.add(what)
        warnings.warn(message, CacheWarning, stacklevel=3)

    def _unwritable(self, exc: BaseException) -> None:
        self.writable = False
        self._warn("unwritable", f"OWS cache folder {self.folder} cannot be written "
                                 f"({type(exc).__name__}: {getattr(exc, 'strerror', None) or exc}): the sweep goes "
                                 "on without storing OWS entries (each is built afresh); accepted: a folder this "
                                 "user can write (--cache DIR), or --no-cache")

    def check_writable(self) -> bool:
        """Make the entry folder and write a probe file in it; False (and one CacheWarning) if that fails.

        Also removes temporary files left by writers that were killed (older than STALE_TMP_S).
        """
        if self.writable is False:
            return False
        folder = self.folder / "ows"
        try:
            folder.mkdir(parents=True, exist_ok=True)
            fd, probe = tempfile.mkstemp(dir=folder, prefix=".probe.", suffix=".tmp")
            os.close(fd)
            os.unlink(probe)
        except OSError as exc:
            self._unwritable(exc)
            return False
        self.writable = True
        self._clean_stale_tmp(folder)
        return True

    @staticmethod
    def _clean_stale_tmp(folder: Path) -> None:
        now = time.time()
        try:
            for p in folder.glob(".*.tmp"):
                try:
                    if now - p.stat().st_mtime > STALE_TMP_S:
                        p.unlink()
                except OSError:
                    pass
        except OSError:
            pass

    # ------------------------------------------------------------------ lookup
    def from_mesh(self, mesh, origin=None, points: str = "exact"):
        """The ObjectWrenchSpace of ``mesh`` (trimesh.Trimesh or path, metres), from disk when cached.

        Same arguments and result as ``ObjectWrenchSpace.from_mesh``; ``mesh`` is the entry's
        ``.mesh`` whether it came from the cache or not.
        """
        from graspsim import ObjectWrenchSpace
        from graspsim.meshio import as_trimesh

        tm = as_trimesh(mesh)
        key = ows_key(np.asarray(tm.vertices), np.asarray(tm.faces), origin, points)
        path = self.path(key)
        damaged = None
        try:
            ows = self._load(path, key, tm)
        except DamagedEntry as exc:
            ows, damaged = None, str(exc)
        if ows is not None:
            self.hits += 1
            return ows
        self.misses += 1
        ows = ObjectWrenchSpace.from_mesh(tm, origin=origin, points=points)
        saved = self._save(path, key, ows)
        if damaged is not None:
            self.rebuilt += 1
            fate = "rebuilt and rewritten" if saved else "rebuilt (not rewritten: the folder cannot be written)"
            if self.report_damaged:
                self._warn(f"damaged:{key}", f"OWS cache entry {path} was unusable ({damaged}): {fate}")
        return ows

    def _load(self, path: Path, key: str, tm):
        """The entry's OWS, None when there is no entry; DamagedEntry when there is one that cannot be used."""
        from graspsim import ObjectWrenchSpace

        if not os.path.lexists(path):
            return None
        if path.is_dir():
            raise DamagedEntry("a directory in its place")
        if not path.is_file():
            raise DamagedEntry("not a regular file")
        try:
            if path.stat().st_size == 0:
                raise DamagedEntry("empty file (0 bytes)")
            with np.load(path, allow_pickle=False) as z:
                names = set(z.files)
                missing = [n for n in (*ARRAYS, "mode", "closed", "key", "checksum") if n not in names]
                if missing:
                    raise DamagedEntry(f"missing {', '.join(missing)}")
                arrays = {name: z[name] for name in ARRAYS}
                mode, closed = str(z["mode"]), bool(z["closed"])
                stored_key, stored_sum = str(z["key"]), str(z["checksum"])
        except DamagedEntry:
            raise
        except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile) as exc:
            raise DamagedEntry(f"unreadable: {type(exc).__name__}: {exc}") from exc
        if stored_key != key:
            raise DamagedEntry(f"a foreign entry, written for key {stored_key[:16]}...")
        if checksum(arrays, mode, closed) != stored_sum:
            raise DamagedEntry("checksum mismatch: its arrays are not the ones written")
        _check_consistent(arrays, mode)
        for a in arrays.values():
            a.setflags(write=False)
        try:
            return ObjectWrenchSpace(**arrays, mode=mode, closed=closed, mesh=tm)
        except TypeError as exc:  # the OWS class changed its fields: a stale layout, not damage
            raise DamagedEntry(f"written for another ObjectWrenchSpace layout ({exc})") from exc

    def _save(self, path: Path, key: str, ows) -> bool:
        """Write the entry atomically; False (one warning) when the folder cannot be written."""
        if self.writable is False:
            return False
        arrays = {name: np.asarray(getattr(ows, name)) for name in ARRAYS}
        tmp = None
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{key[:16]}.", suffix=".tmp")
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, mode=np.array(ows.mode), closed=np.array(ows.closed), key=np.array(key),
                         checksum=np.array(checksum(arrays, ows.mode, ows.closed)), **arrays)
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)  # a directory where the entry goes (it bears our key's name)
            os.replace(tmp, path)
            tmp = None
            self.writable = True
            return True
        except OSError as exc:
            self._unwritable(exc)
            return False
        finally:
            if tmp is not None:
                try:
                    os.unlink(tmp)
                except OSError:
                    pass


def _check_consistent(a: dict[str, np.ndarray], mode: str) -> None:
    """Shapes, finiteness and the wrenches / directions recomputed from points, normals and origin."""
    from graspsim.measure.wrench import wrenches

    v, fv, fn = a["vertices"], a["face_vertices"], a["face_normals"]
    if v.ndim != 2 or v.shape[1] not in (2, 3):
        raise DamagedEntry(f"vertices of shape {v.shape}")
    d = v.shape[1]
    k = a["points"].shape[0] if a["points"].ndim == 2 else -1
    expect = {"origin": (d,), "points": (k, d), "directions": (k, d), "wrenches": (k, 3 if d == 2 else 6),
              "faces": (k,), "corner_vertex": (k,), "face_normals": (fv.shape[0], d)}
    for name, shape in expect.items():
        if a[name].shape != shape:
            raise DamagedEntry(f"{name} of shape {a[name].shape}, expected {shape}")
    n_used = fv.shape[0] - a["skipped_faces"].size
    rows = n_used * fv.shape[1] if mode == "exact" else n_used
    if k != rows:
        raise DamagedEntry(f"{k} OWS points for {n_used} faces in mode {mode!r} (expected {rows})")
    for name in ("origin", "points", "directions", "wrenches", "vertices", "face_normals"):
        if not np.all(np.isfinite(a[name])):
            raise DamagedEntry(f"non-finite numbers in {name}")
    faces = a["faces"]
    if faces.size and (faces.min() < 0 or faces.max() >= fv.shape[0]):
        raise DamagedEntry("face indices out of range")
    if fv.size and (fv.min() < 0 or fv.max() >= v.shape[0]):
        raise DamagedEntry("vertex indices out of range")
    if not np.allclose(a["directions"], -fn[faces], rtol=0.0, atol=1e-12):
        raise DamagedEntry("directions differ from the face normals")
    scale = max(1.0, float(np.abs(v).max(initial=0.0)))
    if not np.allclose(a["wrenches"], wrenches(a["points"], a["directions"], a["origin"]), rtol=1e-12,
                       atol=1e-12 * scale):
        raise DamagedEntry("wrenches differ from those of its points and directions")


_ACTIVE: OwsCache | None = None


def use_cache(folder: str | Path | None | bool = True, *, writable: bool | None = None,
              report_damaged: bool = True) -> OwsCache | None:
    """Turn the process-wide OWS cache on (``True``: the default folder; a path: that folder) or off (``False``/None).

    writable, report_damaged : see :class:`OwsCache`.
    """
    global _ACTIVE
    if folder is False or folder is None:
        _ACTIVE = None
    else:
        _ACTIVE = OwsCache(None if folder is True else folder, writable=writable, report_damaged=report_damaged)
    return _ACTIVE


def active_cache() -> OwsCache | None:
    """The OWS cache turned on by :func:`use_cache` in this process, or None."""
    return _ACTIVE
