"""``python -m planner.experiments {functions,paths}``: reproduce the paper's tables and figures."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from planner.experiments import functions, paths
from planner.runtime import tune_allocator

DEFAULTS = {"functions": (30, 500), "paths": (300, 300)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m planner.experiments", description=__doc__)
    parser.add_argument("experiment", choices=["functions", "paths"])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--population", type=int, help="default: 30 (functions), 300 (paths)")
    parser.add_argument("--iterations", type=int, help="default: 500 (functions), 300 (paths)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("out"))
    parser.add_argument("--no-plots", action="store_true")
    args = parser.parse_args(argv)
    tune_allocator()
    population, iterations = DEFAULTS[args.experiment]
    module = functions if args.experiment == "functions" else paths
    results = module.run(args.runs, args.population or population,
                         args.iterations or iterations, args.seed)
    table = module.report(results)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"{args.experiment}.md").write_text(table)
    print(table)
    if not args.no_plots:
        for path in module.plot(results, args.out):
            print(f"wrote {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
