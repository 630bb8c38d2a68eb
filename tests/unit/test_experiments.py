"""Smoke tests: every experiment runs end to end with 2 runs and a tiny budget."""

import json
from importlib import resources

import pytest

from planner import Map, plan
from planner.experiments import ablation, paths, sweep
from planner.experiments.__main__ import main
from planner.experiments.tables import parse_markdown
from planner.optimizers import GWOWOA

PNG = b"\x89PNG\r\n\x1a\n"


def test_map_files_load_and_are_valid():
    for case in ("case1", "case2"):
        text = resources.files("planner.experiments").joinpath(f"maps/{case}.json").read_text()
        Map.from_dict(json.loads(text)).validate()


@pytest.mark.parametrize(("experiment", "rows", "figures"), [
    ("functions", 5 * 4, ["fig4_F1.png", "fig8_F5.png"]),
    ("paths", 2 * 8, ["fig9_case1_paths.png", "fig12_case2_convergence.png"]),
])
def test_experiment_writes_a_table_and_figures(tmp_path, experiment, rows, figures):
    assert main([experiment, "--runs", "2", "--iterations", "15", "--population", "12",
                 "--out", str(tmp_path)]) == 0
    table = parse_markdown((tmp_path / f"{experiment}.md").read_text())
    assert len(table) == rows
    for row in table:
        best = row["best"]
        assert best == "-" or float(best) == float(best)  # a number, not NaN
    for name in figures:
        assert (tmp_path / name).read_bytes()[:8] == PNG


def test_ablation_quick_writes_one_row_per_reading(tmp_path):
    assert main(["ablation", "--quick", "--runs", "2", "--out", str(tmp_path)]) == 0
    table = parse_markdown((tmp_path / "ablation.md").read_text())
    assert [row["reading"] for row in table[:-1]] == [r.label for r in ablation.READINGS]
    for row in table[:-1]:
        for name in ("F1", "F2", "F3", "F4", "F5"):
            value = float(row[f"{name} mean"])
            assert value == value  # a number, not NaN
        for case in ("case1", "case2"):
            done, runs = row[f"{case} feasible"].split("/")
            assert runs == "2" and 0 <= int(done) <= 2


def test_ablation_default_reading_plans_as_plan_does():
    # The ablation re-runs plan()'s pipeline to swap in any reading; for the default reading
    # it must be plan() itself, or the table would not describe the planner.
    m = Map.from_dict(paths.load_map("case1"))
    ours = ablation.plan_path(m, GWOWOA(), 0.7, 12, 15, seed=3)
    theirs = plan(m, {"algorithm": "gwo-woa", "search": "2d", "nodes": 3, "population": 12,
                      "iterations": 15, "seeding": "none", "seed": 3,
                      "stall_iterations": 0})
    assert ours.feasible == theirs.feasible
    assert ours.length == pytest.approx(theirs.length, rel=1e-12)


def test_sweep_quick_writes_cells_and_budget_summary(tmp_path):
    assert main(["sweep", "--quick", "--runs", "2", "--out", str(tmp_path)]) == 0
    cells_text, summary_text = (tmp_path / "sweep.md").read_text().split("\n\n")
    cells = parse_markdown(cells_text)
    # F1-F3 and F5 at dimension 10, F4 at its own 4-D, for each of 1 x 2 budgets.
    assert len(cells) == 5 * 2
    assert {row["dim"] for row in cells if row["function"] == "F4"} == {"4"}
    summary = parse_markdown(summary_text)
    assert [(row["agents"], row["iterations"]) for row in summary] == [("8", "10"), ("8", "20")]


def test_concordant_pairs_count_the_paper_order():
    paper = {"gwo": 3.0, "pso": 4.0, "woa": 1.0, "gwo-woa": 2.0}
    assert sweep.concordant_pairs(paper, paper) == (6, 6)
    reverse = {k: -v for k, v in paper.items()}
    assert sweep.concordant_pairs(reverse, paper) == (0, 6)
    tied = {**paper, "pso": 1.0}  # the paper's ties are not counted
    assert sweep.concordant_pairs(paper, tied)[1] == 5
