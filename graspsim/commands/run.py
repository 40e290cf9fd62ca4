"""``graspsim run SCENARIO.toml --out DIR``: run one scenario's sweep headless."""

from __future__ import annotations

import argparse

from graspsim.commands import streaming

NAME = "run"
HELP = "Run a scenario file's sweep headless: results.csv, meta.json and PNG plots in --out."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario file (TOML, see docs/scenarios.md)")
    parser.add_argument("--out", required=True, help="output folder (must be new or empty, unless --force)")
    parser.add_argument("--force", action="store_true",
                        help="replace an earlier graspsim run in --out (the folder is cleared first)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    parser.add_argument("--no-plots", action="store_true", help="write results.csv and meta.json only")
    parser.add_argument("--rrd", action=argparse.BooleanOptionalAction, default=True,
                        help="also record DIR/run.rrd for the rerun viewer and DIR/map.png (default: on; "
                             "see docs/recording.md)")
    streaming.add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from graspsim.scenario import load_scenario
    from graspsim.sweep import run_sweep

    scenario = load_scenario(args.scenario)
    recorder = None
    live = streaming.open_live(args)
    if args.rrd or live is not None:
        from pathlib import Path

        from graspsim.record import Recorder

        recorder = Recorder(Path(args.out) / "run.rrd" if args.rrd else None,
                            png=False if args.no_plots or not args.rrd else Path(args.out) / "map.png",
                            stream=streaming.stream_url(live))
    result = run_sweep(scenario, args.out, force=args.force, progress=not args.no_progress,
                       plots=not args.no_plots, recorder=recorder)
    print(f"{result.steps} step(s) in {result.wall_time_s:.2f} s -> {result.csv}")
    for p in result.plots:
        print(f"plot: {p}")
    if recorder is not None and recorder.path is not None:
        print(f"recording: {recorder.path} (open it with `graspsim view {args.out}`)")
    streaming.finish(live)
    return 0
