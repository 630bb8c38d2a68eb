"""One entry point for the benchmarks: ``python -m tests.bench`` lists them, ``python -m
tests.bench NAME [ARGS...]`` runs ``tests/bench/bench_NAME.py`` with those arguments."""

from __future__ import annotations

import ast
import runpy
import sys
from pathlib import Path

HERE = Path(__file__).parent


def benchmarks() -> dict[str, str]:
    """Each benchmark's name and the first paragraph of its docstring, read without
    importing it (some need packages of their own, such as mealpy)."""
    found = {}
    for path in sorted(HERE.glob("bench_*.py")):
        doc = ast.get_docstring(ast.parse(path.read_text())) or ""
        found[path.stem.removeprefix("bench_")] = " ".join(doc.split("\n\n")[0].split())
    return found


def main(argv: list[str]) -> int:
    known = benchmarks()
    if not argv or argv[0] in ("-h", "--help"):
        width = max(map(len, known))
        print("usage: python -m tests.bench NAME [ARGS...]   (NAME --help for its options)\n")
        for name, summary in known.items():
            print(f"  {name:<{width}}  {summary}")
        return 0
    name, *rest = argv
    if name not in known:
        print(f"no benchmark {name!r}; one of: {', '.join(known)}", file=sys.stderr)
        return 2
    module = f"tests.bench.bench_{name}"
    sys.argv = [module, *rest]
    runpy.run_module(module, run_name="__main__", alter_sys=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
