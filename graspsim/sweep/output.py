"""Output folders and provenance: refuse to mix runs, clear on ``--force``, write meta.json.

Policy (docs/scenarios.md, "Output folder"): a run writes into ``--out DIR``.
A missing or empty DIR is used as is. A non-empty DIR is refused unless
``force`` is set; with ``force`` it is cleared, but only when it holds the
marker file of a graspsim output (``meta.json`` for a run, ``paper.json``
for a paper replay), so a mistyped ``--out`` never empties an unrelated
folder.
"""

from __future__ import annotations

import json
import platform
import shutil
import sys
from importlib import metadata
from pathlib import Path

from graspsim.errors import InvalidInputError

#: distributions whose versions meta.json and paper.json record (names as pip knows them)
PACKAGES = ("graspsim", "numpy", "scipy", "highspy", "trimesh", "mujoco", "mink", "daqp", "rerun-sdk",
            "matplotlib", "tqdm")


def prepare_out_dir(out: str | Path, force: bool, marker: str = "meta.json") -> Path:
    """Create (or, with ``force``, clear) the output folder ``out`` and return it."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidInputError(f"--out {out} is a file, not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise InvalidInputError(
                f"--out {out} already holds results; choose another folder or pass --force to replace them"
            )
        if not (out / marker).is_file():
            raise InvalidInputError(
                f"--out {out} is not empty and holds no {marker}, so it does not look like a graspsim "
                "output folder; not clearing it even with --force"
            )
        for child in out.iterdir():
            if child.is_dir() and not child.is_symlink():
                shutil.rmtree(child)
            else:
                child.unlink()
    out.mkdir(parents=True, exist_ok=True)
    return out


def package_versions() -> dict[str, str]:
    """Versions of Python and of the packages that shape the numbers."""
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            mod = sys.modules.get(name)
            out[name] = str(getattr(mod, "__version__", "unknown"))
    return out


def write_json(path: Path, data: dict) -> None:
    """Write ``data`` as indented JSON, atomically (write then rename)."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n", encoding="utf-8")
    tmp.replace(path)
