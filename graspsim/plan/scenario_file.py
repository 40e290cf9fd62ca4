"""Write a planned grasp as a single-step robot scenario (TOML) that ``graspsim run`` and
``graspsim validate`` read unchanged.

The file repeats the planned scenario's ``[object]``, ``[measure]`` and ``[robot]``
sections (paths made relative to the new file's folder) and holds the planned
``[palm]`` (object frame, fixed) and ``[grasp]`` (parameters fixed, no drive); it has
no ``[sweep]``, so it is one step. Floats are written with ``repr``, which TOML reads
back bit for bit: the step ``graspsim run`` computes is the planner's.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v + 0.0)
    if isinstance(v, (str, Path)):
        return json.dumps(str(v))
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} to TOML")


def _section(name: str, table: dict) -> list[str]:
    lines = [f"[{name}]"]
    lines += [f"{k} = {_value(v)}" for k, v in table.items() if v is not None]
    return lines + [""]


def _rel(path, folder: Path) -> str:
    """``path`` relative to ``folder`` when they share a folder below the root, else absolute."""
    target, here = Path(path).resolve(), folder.resolve()
    try:
        common = Path(os.path.commonpath([target, here]))
        if common.parent == common:  # only the root (or another drive) in common: keep it absolute
            return target.as_posix()
        return Path(os.path.relpath(target, here)).as_posix()
    except ValueError:
        return target.as_posix()


def _hand_keys(r, folder: Path) -> dict:
    """The [robot] keys of a hand other than the repository's (docs/hands.md)."""
    if getattr(r, "hand", None) is None:
        return {}
    from graspsim.robot.hand import hand_table

    keys = hand_table(r.hand, lambda p: _rel(p, folder))
    if r.model is not None:  # [robot] model wins over the hand's
        keys.pop("model", None)
    return keys


def scenario_text(scenario, palm: dict, grasp: dict, folder: Path, *, name: str, title: str,
                  comment: str = "") -> str:
    """The TOML text of ``scenario`` (a loaded robot scenario) with ``palm`` / ``grasp`` tables
    as sections, for a file in ``folder``."""
    obj, m, r = scenario.object, scenario.measure, scenario.robot
    lines = [f"# {line}" for line in comment.splitlines()] + [
        "version = 1", f"name = {_value(name)}", f"title = {_value(title)}", ""]
    lines += _section("object", {"mesh": _rel(obj.mesh, folder), "scale": obj.scale if obj.scale != 1.0 else None})
    lines += _section("measure", {
        "origin": list(m.origin) if m.origin is not None else None, "friction": m.friction,
        "max_force": m.max_force, "edges": m.edges, "points": m.points, "negative": m.negative,
        "torque_scale": m.torque_scale, "snap_tolerance": m.snap_tolerance})
    if r is not None:
        lines += _section("robot", {
            "model": _rel(r.model, folder) if r.model is not None else None,
            "object_position": list(r.object_position) if r.object_position is not None else None,
            "object_quat": list(r.object_quat) if r.object_quat is not None else None,
            "ik": dict(r.ik) if r.ik else None, "warm_start": r.warm_start, "inscribed_ball": r.inscribed_ball,
            "warm_start_chain": getattr(r, "warm_start_chain", None), **_hand_keys(r, folder)})
    lines += _section("palm", palm)
    lines += _section("grasp", grasp)
    return "\n".join(lines)


def write_scenario(path: Path, scenario, palm: dict, grasp: dict, **kw) -> Path:
    path = Path(path)
    path.write_text(scenario_text(scenario, palm, grasp, path.parent, **kw), encoding="utf-8")
    return path
