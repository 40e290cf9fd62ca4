"""``graspsim results DIR``: summary table of a sweep's results store, and CSV export."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "results"
HELP = "Summarise the results store of a `graspsim sweep` folder (per scenario: done, failed, left) and export CSV."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", help="the --out folder of `graspsim sweep`")
    parser.add_argument("--csv", default=None, help="CSV file to write (default DIR/results.csv)")
    parser.add_argument("--no-csv", action="store_true", help="print the summary only")
    parser.add_argument("--errors", action="store_true", help="also list each failed step with its error")


def run(args: argparse.Namespace) -> int:
    from graspsim.store import ResultStore, export_csv, format_runs, format_summary, summarize

    with ResultStore.open(args.dir, readonly=True) as store:  # reads a folder it cannot write, too
        print(format_summary(summarize(store)))
        print(format_runs(store))
        if args.errors:
            names = {i.hash: i.name for i in store.scenarios()}
            for r in store.rows():
                if r.failed:
                    print(f"{names.get(r.scenario_hash, r.scenario_hash[:12])} step {r.step} {r.params}: {r.error}")
        if not args.no_csv:
            path = Path(args.csv) if args.csv else Path(args.dir) / "results.csv"
            n = export_csv(store, path)
            print(f"{n} row(s) -> {path}")
    return 0
