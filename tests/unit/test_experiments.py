"""Smoke test: both experiments run end to end with 2 runs and few iterations."""

import json
from importlib import resources

import pytest

from planner import Map
from planner.experiments.__main__ import main
from planner.experiments.tables import parse_markdown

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
