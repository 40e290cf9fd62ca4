"""``graspsim validate SCENARIO.toml --out DIR``: physical check of a robot sweep in MuJoCo."""

from __future__ import annotations

import argparse

NAME = "validate"
HELP = ("Simulate each step of a robot scenario in MuJoCo and find the breaking push at the fatal spot: "
        "validate.csv, validate.json, validate.png in --out (docs/physics.md).")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="robot scenario file (TOML with [robot]/[palm]/[grasp])")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--edges", type=int, default=32, help="pyramid edges for M (default 32)")
    parser.add_argument("--every", type=int, default=1, help="check every N-th step only (default 1)")
    parser.add_argument("--gravity", action="store_true", help="simulate with gravity (default off)")
    parser.add_argument("--squeeze", type=float, default=1.0,
                        help="finger set points ask for squeeze x F_i at the IK pose (default 1)")
    parser.add_argument("--density", type=float, default=500.0, help="object density [kg/m^3] (default 500)")
    parser.add_argument("--rrd", action=argparse.BooleanOptionalAction, default=True,
                        help="record the checked grasps into OUT/validate.rrd (default on)")


def run(args: argparse.Namespace) -> int:
    from graspsim.physics.settings import SimSettings
    from graspsim.physics.validate import validate_scenario
    from graspsim.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    settings = SimSettings(gravity=args.gravity, squeeze=args.squeeze, density=args.density)
    recorder = None
    if args.rrd:
        from pathlib import Path

        from graspsim.record import Recorder

        Path(args.out).mkdir(parents=True, exist_ok=True)
        recorder = Recorder(Path(args.out) / "validate.rrd", png=False)
    summary = validate_scenario(scenario, args.out, settings, edges=args.edges, every=args.every,
                                recorder=recorder, progress=True)
    print(f"{summary['force_closure_steps']} force-closure step(s) of {summary['steps']}: "
          f"0.9 M holds and 1.1 M slips in {summary['agree_0.9_1.1']}, median breaking push / M = "
          f"{summary['median_ratio']}")
    return 0
