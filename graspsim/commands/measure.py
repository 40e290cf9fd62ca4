"""``graspsim measure GRASP.toml``: the measure of one grasp, printed."""

from __future__ import annotations

import json
import sys

import numpy as np

from graspsim.commands import streaming

NAME = "measure"
HELP = "compute the grasp measure M of one grasp file (a scenario without a sweep)"


def add_arguments(parser) -> None:
    parser.add_argument("grasp", help="grasp file (TOML, the scenario format of docs/scenarios.md)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument("--map", action="store_true", help="also compute the resistibility map (min, max)")
    parser.add_argument("--rrd", metavar="FILE", help="record the grasp and its map into FILE (.rrd, for "
                        "`graspsim view`) and a PNG next to it")
    streaming.add_arguments(parser)


def run(args) -> int:
    """Errors name the grasp file (one line at the CLI, exit status 2)."""
    from graspsim.errors import GraspsimError

    try:
        return _run(args)
    except GraspsimError as exc:
        if str(args.grasp) in str(exc) or str(exc).startswith("/"):
            raise
        try:
            located = type(exc)(f"{args.grasp}: {exc}")
        except Exception:  # an error type that takes other arguments: keep it as it is
            raise exc from None
        raise located from exc


def _run(args) -> int:
    from graspsim import grasp_quality, resistibility
    from graspsim.scenario import load_scenario
    from graspsim.sweep.measure_step import MeasureStep

    scenario = load_scenario(args.grasp)
    step = MeasureStep(scenario)
    params = {name: 0.0 for name in scenario.sweep.names}  # contacts at their `point`
    contacts = step.contacts(params)
    m = scenario.measure
    q = grasp_quality(step.ows, contacts, edges=m.edges, negative=m.negative, surface_tol=float("inf"))
    out = q.as_dict()
    out["grasp"] = str(args.grasp)
    out["object_points"] = len(step.ows)
    out["contacts"] = [
        {"point": c.point.tolist(), "normal": c.normal.tolist(), "friction": c.friction, "max_force": c.max_force}
        for c in contacts
    ]
    r = None
    live = streaming.open_live(args)
    if args.map or args.rrd or live is not None:
        r = resistibility(step.ows, contacts, edges=m.edges, surface_tol=float("inf"))
    if args.map:
        out["map"] = {"min": r.minimum, "max": float(np.nanmax(r.corner)), "time_ms": 1e3 * r.time_s}
    if args.rrd or live is not None:
        from graspsim.record import record_grasp

        try:
            out["recording"] = [str(p) for p in record_grasp(args.rrd, step.ows, contacts, q, scenario=scenario,
                                                             resistibility=r, edges=m.edges,
                                                             stream=streaming.stream_url(live))]
        except (OSError, RuntimeError) as exc:  # an unwritable --rrd (rerun reports it as a RuntimeError)
            from graspsim.output_errors import output_error

            raise output_error("--rrd", args.rrd, exc, "a file in a folder this user can write") from exc
    if args.json:
        json.dump(out, sys.stdout, indent=2)
        print()
        streaming.finish(live)
        return 0
    print(f"grasp: {scenario.title}  ({len(contacts)} contacts, {len(step.ows)} OWS points)")
    print(f"M = {q.value:+.6g} N   force closure: {'yes' if q.force_closure else 'no'}")
    if q.fatal is not None:
        p, f = q.fatal.point, q.fatal.force
        print(f"fatal spot: face {q.fatal.face} at {_vec(p)} m, fatal force {_vec(f)} N (|f| = {np.linalg.norm(f):.6g} N)")
    else:
        print(f"least helping force: {q.helping_total:.6g} N in {len(q.helping)} push(es):")
        for h in q.helping:
            print(f"  face {h.face} at {_vec(h.point)} m: {_vec(h.force)} N ({h.magnitude:.6g} N)")
    if args.map:
        print(f"resistibility map: {out['map']['min']:.6g} N (weakest) .. {out['map']['max']:.6g} N (strongest)")
    print(f"time: {1e3 * q.time_s:.2f} ms ({q.n_lps} LPs)")
    if args.rrd:
        print(f"recording: {', '.join(out['recording'])} (open it with `graspsim view {args.rrd}`)")
    streaming.finish(live)
    return 0


def _vec(v) -> str:
    return "[" + ", ".join(f"{x:+.5g}" for x in v) + "]"
