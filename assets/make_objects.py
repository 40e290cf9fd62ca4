"""Regenerate graspsim's built-in objects (dolphin, rook, boomerang, lion).

    python assets/make_objects.py                  # all objects, both resolutions, into assets/objects/
    python assets/make_objects.py --out DIR rook   # only the rook, into DIR
    python assets/make_objects.py --resolution coarse

Each object is an implicit model (assets/meshgen/models.py) meshed by marching
cubes and decimated by quadric edge collapse to exactly 1,000 (coarse) or
10,000 (fine) faces, written as binary STL in metres. The output is
deterministic: the same bytes on every run (tests/test_assets.py checks it).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from meshgen import MODELS, RESOLUTIONS, build_object, stl_bytes  # noqa: E402


def write_object(name: str, resolution: str, out: Path) -> Path:
    """Build one object and write ``out/<name>_<resolution>.stl``; returns the path."""
    vertices, faces = build_object(name, resolution)
    path = out / f"{name}_{resolution}.stl"
    path.write_bytes(stl_bytes(vertices, faces, f"graspsim built-in object {name} {resolution}, metres"))
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE / "objects", help="output folder")
    parser.add_argument("--resolution", choices=RESOLUTIONS, action="append", help="default: both")
    parser.add_argument("names", nargs="*", help=f"objects (default: all of {', '.join(MODELS)})")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.names) - set(MODELS))
    if unknown:
        parser.error(f"unknown objects {unknown}; known: {list(MODELS)}")
    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.names or list(MODELS):
        for res in args.resolution or RESOLUTIONS:
            start = time.perf_counter()
            path = write_object(name, res, args.out)
            print(f"{path.name}: {path.stat().st_size} bytes, {time.perf_counter() - start:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
