"""Record one grasp (no sweep) with its resistibility map: ``graspsim measure GRASP.toml --rrd FILE``."""

from __future__ import annotations

from pathlib import Path

from graspsim.record.recorder import Recorder


def record_grasp(path: str | Path | None, ows, contacts, quality, *, scenario=None, resistibility=None,
                 edges: int | None = None, png: str | Path | bool | None = None,
                 stream: str | None = None) -> list[Path]:
    """Write ``path`` (.rrd) holding one step: ``ows``'s object coloured by the map of ``contacts``.

    quality : the ``graspsim.Quality`` of the contacts. resistibility : a ready map (else
    computed). png : see :class:`Recorder` (default ``path`` with suffix ``.png``).
    stream : a rerun gRPC URL to stream the step to live (``path`` None: stream only).
    Returns the files written.
    """
    rec = Recorder(path, png=png, name=getattr(scenario, "name", None), stream=stream, background=False)  # one step: nothing to overlap
    rec.begin(scenario)
    state = {"ows": ows, "contacts": tuple(contacts), "quality": quality, "resistibility": resistibility,
             "edges": edges}
    try:
        rec.log_step(0, {}, {"measure": float(quality.value)}, state)
    finally:
        files = rec.end()
    return files
