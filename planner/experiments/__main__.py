"""``python -m planner.experiments {functions,paths,ablation,sweep}``: the paper's tables,
the ablation of its readings and the budget sweep for Table 2."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from planner.experiments import ablation, functions, paths, sweep
from planner.optimizers import WOA
from planner.optimizers.woa import MEMBERS
from planner.runtime import tune_allocator

DEFAULTS = {"functions": (30, 500), "paths": (300, 300)}


def _ints(text: str) -> tuple[int, ...]:
    return tuple(int(v) for v in text.split(","))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m planner.experiments", description=__doc__)
    parser.add_argument("experiment", choices=["functions", "paths", "ablation", "sweep"])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--population", type=int, help="default: 30 (functions), 300 (paths)")
    parser.add_argument("--iterations", type=int, help="default: 500 (functions), 300 (paths)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("out"))
    parser.add_argument("--no-plots", action="store_true")
    parser.add_argument("--quick", action="store_true",
                        help="ablation, sweep: a tiny budget, to check that they run")
    parser.add_argument("--dims", type=_ints, help="sweep: dimensions, e.g. 10,30")
    parser.add_argument("--agents", type=_ints, help="sweep: agent counts, e.g. 30,50,300")
    parser.add_argument("--budgets", type=_ints, help="sweep: iterations, e.g. 500,1000,2000")
    parser.add_argument("--woa-member", choices=MEMBERS, default="whole",
                        help="functions: WOA's X_rand, one whole whale (the WOA paper's "
                             "text) or a member per coordinate (its MATLAB code)")
    args = parser.parse_args(argv)
    tune_allocator()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.experiment == "ablation":
        budget = ablation.QUICK_BUDGET if args.quick else ablation.PAPER_BUDGET
        table = ablation.report(ablation.run(args.runs, args.seed, budget))
    elif args.experiment == "sweep":
        grid = sweep.QUICK_GRID if args.quick else sweep.FULL_GRID
        grid = sweep.Grid(args.dims or grid.dims, args.agents or grid.agents,
                          args.budgets or grid.iterations)
        table = sweep.report(sweep.run(args.runs, args.seed, grid), grid)
    else:
        population, iterations = DEFAULTS[args.experiment]
        population, iterations = args.population or population, args.iterations or iterations
        if args.experiment == "functions":
            module = functions
            results = functions.run(args.runs, population, iterations, args.seed,
                                    {"woa": WOA(member=args.woa_member)})
        else:
            module = paths
            results = paths.run(args.runs, population, iterations, args.seed)
        table = module.report(results)
        if not args.no_plots:
            for path in module.plot(results, args.out):
                print(f"wrote {path}", file=sys.stderr)
    (args.out / f"{args.experiment}.md").write_text(table)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
