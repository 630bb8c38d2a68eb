"""The optimisers, by the names the API uses."""

from collections.abc import Mapping
from types import MappingProxyType

from planner.optimizers.base import Algorithm, Iteration, OptimizeResult, minimize
from planner.optimizers.gwo import GWO
from planner.optimizers.gwo_woa import GWOWOA
from planner.optimizers.pso import PSO
from planner.optimizers.woa import WOA

ALGORITHMS: Mapping[str, type] = MappingProxyType(
    {"gwo-woa": GWOWOA, "gwo": GWO, "woa": WOA, "pso": PSO}
)


def make_algorithm(name: str) -> Algorithm:
    try:
        return ALGORITHMS[name]()
    except KeyError:
        raise ValueError(f"unknown algorithm {name!r}; one of {sorted(ALGORITHMS)}") from None


__all__ = ["ALGORITHMS", "GWO", "GWOWOA", "PSO", "WOA", "Algorithm", "Iteration", "OptimizeResult",
           "make_algorithm", "minimize"]
