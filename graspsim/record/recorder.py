"""Record a sweep into a rerun ``.rrd`` file, step by step (headless: the file is written, no viewer).

The runner calls ``begin(scenario, step)``, then ``log_step(index, params, row, extra)``
after each step (``extra``: the step's ``last_state()``, see :mod:`graspsim.record.state`),
then ``end()``. Per step, on the timelines ``step`` and one per sweep parameter
(``<name>_u<unit>``: the value in micro-units as an integer, e.g. ``offset_um``):
the object coloured by its resistibility map (blue strong, red weak, normalised per step),
the colour bar and the legend, the fatal force or the helping forces, the contacts with
their friction pyramids and max-force arrows, the arm and hand when the step has them,
and the time series M, F_i, IK residuals. What does not change is logged once, static.
Entity paths: the constants below (docs/recording.md).
"""

from __future__ import annotations

import re
import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from graspsim.record import geometry as geo
from graspsim.record.robot_geoms import geom_poses, robot_geoms
from graspsim.record.state import StepState, normalise_state

APP_ID = "graspsim"
OBJECT = "world/object"
MESH = "world/object/mesh"
FATAL = "world/object/fatal"
HELPING = "world/object/helping"
CONTACTS = "world/object/contacts/points"
CONES = "world/object/contacts/cones"
FORCES = "world/object/contacts/max_force"
BAR = "world/object/colour_bar"
ROBOT = "world/robot"
LEGEND = "legend"
PLOT_M = "plots/measure"
PLOT_MAP_MIN, PLOT_MAP_MAX = "plots/map/min", "plots/map/max"
PLOT_F = "plots/force/F{}"
PLOT_RES = "plots/ik_residual/tip{}"

_SAFE = re.compile(r"[^A-Za-z0-9_\-]")


def timeline_name(name: str, unit: str | None) -> str:
    """Timeline of sweep parameter ``name``: its value in micro-``unit`` as an integer (``offset_um``)."""
    return f"{name}_u{_SAFE.sub('', unit or '')}"


def blueprint() -> rrb.Blueprint:
    """Default layout: the 3D scene left; the time series and the legend right."""
    return rrb.Blueprint(rrb.Horizontal(
        rrb.Spatial3DView(origin="world", name="grasp"),
        rrb.Vertical(rrb.TimeSeriesView(origin="plots", name="M, F_i, IK residuals"),
                     rrb.TextDocumentView(origin=LEGEND, name="legend"), row_shares=[3, 2]),
        column_shares=[3, 2],
    ))


class Recorder:
    """Writes one ``.rrd`` file for a sweep (the runner's ``recorder=``).

    path : the ``.rrd`` file. png : the PNG of the coloured object at the last step
    (default ``path`` with suffix ``.png``; False for none). compute_map : compute the
    resistibility map when the step did not hand one over (about 100 ms for a 10k-face mesh).
    """

    def __init__(self, path: str | Path, *, png: str | Path | bool | None = None, compute_map: bool = True,
                 name: str | None = None) -> None:
        self.path = Path(path)
        self.png = None if png is False else (self.path.with_suffix(".png") if png in (None, True) else Path(png))
        self.compute_map = compute_map
        self.name = name
        self.rec: rr.RecordingStream | None = None
        self.steps = 0
        self.log_time_s = 0.0      # time spent logging, map computation excluded [s]
        self.map_time_s = 0.0      # time spent computing maps [s]
        self.last_colors: np.ndarray | None = None   # (V, 4) or (F, 4) uint8 of the last step
        self._units: dict[str, str | None] = {}
        self._scale: float | None = None
        self._edges = 8
        self._object_done = False
        self._geoms: list | None = None
        self._png_state: dict | None = None
        self._n_series: dict[str, int] = {}
        self._size = 0.1
        self._scenario = self._step = None
        self._title = self.path.stem

    # ------------------------------------------------------------------ protocol
    def begin(self, scenario, step=None) -> None:
        """Open the file and log what is static (series styles, the layout)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rec = rr.RecordingStream(APP_ID, recording_id=None)
        self.rec.save(self.path, default_blueprint=blueprint())
        self.rec.send_recording_name(self.name or getattr(scenario, "name", None) or self.path.stem)
        self._scenario, self._step = scenario, step
        self._units = {n: scenario.sweep.unit(n) for n in scenario.sweep.names} if scenario is not None else {}
        self._edges = int(scenario.measure.edges) if scenario is not None else 8
        self._title = getattr(scenario, "title", None) or self.path.stem
        self.rec.log(PLOT_M, rr.SeriesLines(names="M [N]", colors=[[40, 40, 40]], widths=2), static=True)
        self.rec.log(PLOT_MAP_MIN, rr.SeriesLines(names="map min [N]", colors=[[220, 30, 30]]), static=True)
        self.rec.log(PLOT_MAP_MAX, rr.SeriesLines(names="map max [N]", colors=[[30, 30, 220]]), static=True)
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    def log_step(self, index: int, params: Mapping[str, float], row: Mapping, extra: Mapping | None = None) -> None:
        """Log step ``index`` (parameter values ``params``, CSV ``row``, the step's ``last_state()``)."""
        if self.rec is None:
            raise RuntimeError("Recorder.log_step called before begin()")
        t0 = time.perf_counter()
        rec = self.rec
        rec.set_time("step", sequence=int(index))
        for n, v in params.items():
            rec.set_time(timeline_name(n, self._units.get(n)), sequence=int(round(1e6 * float(v))))
        m = row.get("measure")
        if m is not None:
            rec.log(PLOT_M, rr.Scalars(float(m)))
        if extra is None and self._step is not None:
            from graspsim.record.adapters import state_from_row

            extra = state_from_row(self._step, row, self._scenario)
        state = normalise_state(extra)
        map_s = 0.0
        if state is not None and state.ows is not None:
            map_s = self._log_state(index, params, state)
        self.steps += 1
        self.map_time_s += map_s
        self.log_time_s += time.perf_counter() - t0 - map_s

    def end(self) -> list[Path]:
        """Flush and close the file; write the PNG. Returns the files written."""
        if self.rec is None:
            return []
        written = [self.path]
        self.rec.flush()
        self.rec.disconnect()
        self.rec = None
        if self.png is not None and self._png_state is not None:
            from graspsim.record.png import draw_map

            written.append(draw_map(self.png, **self._png_state))
        return written

    # ------------------------------------------------------------------ parts
    def _log_state(self, index: int, params: Mapping[str, float], s: StepState) -> float:
        rec, ows = self.rec, s.ows
        self._size = float(ows.size)
        if not self._object_done:
            self._log_object(ows)
        if s.object_pose is not None:
            R, t = s.object_pose
            rec.log(OBJECT, rr.Transform3D(translation=t, mat3x3=R))
        if s.model is not None:
            self._log_robot(s)
        contacts = s.contacts
        forces = s.forces if s.forces is not None else np.array([c.max_force for c in contacts], float)
        if self._scale is None:
            self._scale = geo.arrow_scale(ows.size, float(forces.max()) if forces.size else 1.0)
        r, q, map_s = s.resistibility, s.quality, 0.0
        edges = s.edges or self._edges
        if self.compute_map and contacts and (r is None or q is None):
            from graspsim import grasp_quality, resistibility

            t0 = time.perf_counter()
            if q is None:  # the step did not hand its quality over: needed for the fatal / helping arrows
                q = grasp_quality(ows, contacts, edges=edges, surface_tol=float("inf"))
            if r is None:
                r = resistibility(ows, contacts, edges=edges, surface_tol=float("inf"))
            map_s = time.perf_counter() - t0
        measure = float(q.value) if q is not None else float("nan")
        fc = bool(q.force_closure) if q is not None else False
        if r is not None:
            self._log_map(index, params, r, measure, fc, ows)
        else:
            self._log_no_map(index, ows)
        pushes = self._log_pushes(q)
        self._log_contacts(contacts, forces, ows)
        if r is not None:
            self._png_state.update(pushes=pushes, contacts=geo.as_points(contacts, "point"))
        for i, f in enumerate(forces, start=1):
            self._series(PLOT_F.format(i), f"F{i} [N]")
            rec.log(PLOT_F.format(i), rr.Scalars(float(f)))
        if s.residuals is not None:
            for i, e in enumerate(s.residuals, start=1):
                self._series(PLOT_RES.format(i), f"tip {i} residual [m]")
                rec.log(PLOT_RES.format(i), rr.Scalars(float(e)))
        return map_s

    def _series(self, path: str, name: str) -> None:
        if path not in self._n_series:
            self._n_series[path] = 1
            self.rec.log(path, rr.SeriesLines(names=name), static=True)

    def _log_object(self, ows) -> None:
        v, f = geo.to3(ows.vertices).astype(np.float32), np.asarray(ows.face_vertices)
        if ows.dim == 3:
            normals = np.zeros_like(v)
            np.add.at(normals, f.reshape(-1), np.repeat(np.asarray(ows.face_normals, np.float32), 3, axis=0))
            normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
            self.rec.log(MESH, rr.Mesh3D(vertex_positions=v, triangle_indices=f.astype(np.uint32),
                                         vertex_normals=normals), static=True)
        else:
            self.rec.log(MESH, rr.LineStrips3D(v[f], radii=0.004 * ows.size), static=True)
        self._object_done = True

    def _log_map(self, index, params, r, measure: float, fc: bool, ows) -> None:
        values = r.vertex if ows.dim == 3 else r.face
        colors = geo.segment_colors(values)
        if ows.dim == 3:
            self.rec.log(MESH, rr.Mesh3D.from_fields(vertex_colors=colors))
        else:
            self.rec.log(MESH, rr.LineStrips3D.from_fields(colors=colors))
        self.last_colors = colors
        ok = np.isfinite(values)
        lo = float(values[ok].min()) if ok.any() else float("nan")
        hi = float(values[ok].max()) if ok.any() else float("nan")
        self.rec.log(PLOT_MAP_MIN, rr.Scalars(lo))
        self.rec.log(PLOT_MAP_MAX, rr.Scalars(hi))
        vmin, vmax = geo.to3(ows.vertices.min(0)), geo.to3(ows.vertices.max(0))
        centers, half, bar_colors, labels = geo.colour_bar(lo, hi, vmin, vmax)
        self.rec.log(BAR, rr.Boxes3D(centers=centers, half_sizes=half, colors=bar_colors, labels=labels,
                                     fill_mode="solid", show_labels=True))
        self.rec.log(LEGEND, rr.TextDocument(
            geo.legend_markdown(index, lo, hi, measure, fc, self._scale or 1.0, dict(params)),
            media_type=rr.MediaType.MARKDOWN))
        self._png_state = dict(ows=ows, values=values, title=f"{self._title}: step {index}",
                               measure=measure, force_closure=fc)

    def _log_no_map(self, index: int, ows) -> None:
        """Grey object and an explaining legend for a step without a map (no contacts, or maps off)."""
        n = len(ows.vertices) if ows.dim == 3 else len(ows.face_vertices)
        grey = np.full((n, 4), 128, np.uint8)
        grey[:, 3] = 255
        self.rec.log(MESH, rr.Mesh3D.from_fields(vertex_colors=grey) if ows.dim == 3
                     else rr.LineStrips3D.from_fields(colors=grey))
        why = "no contact carries force at this step" if self.compute_map else "maps are off (compute_map=False)"
        self.rec.log(LEGEND, rr.TextDocument(f"### Step {index}: no resistibility map\n\n{why}.",
                                             media_type=rr.MediaType.MARKDOWN))
        self.last_colors = grey

    def _log_pushes(self, q) -> list:
        scale = self._scale or 1.0
        fatal = [q.fatal] if q is not None and q.fatal is not None else []
        helping = list(q.helping) if q is not None and not fatal else []
        for path, items, color, label in ((FATAL, fatal, geo.FATAL_COLOR, "fatal M u*"),
                                          (HELPING, helping, geo.HELPING_COLOR, "helping")):
            o, v = geo.push_arrows(geo.as_points(items, "point"), geo.as_points(items, "force"), scale)
            labels = [f"{label}: {np.linalg.norm(x.force):.4g} N" for x in items]
            self.rec.log(path, rr.Arrows3D(origins=o, vectors=v, colors=[color] * len(items), labels=labels,
                                           radii=[0.003 * self._size] * len(items)))
        return [(np.asarray(x.point), np.asarray(x.force)) for x in fatal + helping]

    def _log_contacts(self, contacts, forces: np.ndarray, ows) -> None:
        pts, nrm = geo.as_points(contacts, "point"), geo.as_points(contacts, "normal")
        n = len(contacts)
        self.rec.log(CONTACTS, rr.Points3D(pts, radii=[0.012 * ows.size] * n, colors=[geo.CONTACT_COLOR] * n,
                                           labels=[f"contact {i}" for i in range(1, n + 1)]))
        strips = []
        for c in contacts:
            strips += geo.friction_cone_strips(c.point, c.normal, c.friction, 0.15 * ows.size, self._edges, ows.dim)
        self.rec.log(CONES, rr.LineStrips3D(strips, colors=[geo.CONE_COLOR] * len(strips),
                                            radii=[0.002 * ows.size] * len(strips)))
        o, v = geo.push_arrows(pts, -nrm * forces[:n, None] if n else nrm, self._scale or 1.0)
        self.rec.log(FORCES, rr.Arrows3D(origins=o, vectors=v, colors=[geo.FORCE_COLOR] * n,
                                         labels=[f"F{i} = {f:.4g} N" for i, f in enumerate(forces[:n], 1)],
                                         radii=[0.003 * ows.size] * n))

    def _log_robot(self, s: StepState) -> None:
        if self._geoms is None:
            self._geoms = robot_geoms(s.model, skip=s.skip_geoms)
            for g in self._geoms:
                self.rec.log(self._geom_path(g), rr.Mesh3D(vertex_positions=g.vertices, triangle_indices=g.faces,
                                                           albedo_factor=g.color), static=True)
        t, R = geom_poses(s.data, self._geoms)
        for g, tk, Rk in zip(self._geoms, t, R):
            self.rec.log(self._geom_path(g), rr.Transform3D(translation=tk, mat3x3=Rk))

    @staticmethod
    def _geom_path(g) -> str:
        return f"{ROBOT}/{_SAFE.sub('_', g.body)}/{_SAFE.sub('_', g.name)}"
