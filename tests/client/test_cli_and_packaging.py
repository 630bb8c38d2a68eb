"""The command line on an example map, and the client installed on its own."""

from __future__ import annotations

import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "clients" / "python" / "examples" / "warehouse.json"
SVG = "{http://www.w3.org/2000/svg}"


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "planner_client", *args], capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize("mode", [[], ["--job"]])
def test_cli_plans_the_example_and_draws_it(live, tmp_path, mode):
    out, svg = tmp_path / "result.json", tmp_path / "path.svg"
    run = cli("plan", str(EXAMPLE), "--url", live.url, "--out", str(out), "--svg", str(svg),
              *mode)
    assert run.returncode == 0, run.stderr
    result = json.loads(out.read_text())
    assert result["feasible"] and "feasible=True" in run.stderr
    if mode:
        # The last progress is the last iteration run: the budget's, or where the best
        # stalled (the defaults end a stalled run early).
        assert "best length" in run.stderr
        assert f"{result['iterations']}/200" in run.stderr
        assert f"iterations={result['iterations']}" in run.stderr
    root = ET.parse(svg).getroot()
    assert root.tag == f"{SVG}svg"
    (polyline,) = root.iter(f"{SVG}polyline")
    assert len(polyline.get("points").split()) == len(result["path"])
    example = json.loads(EXAMPLE.read_text())
    circles = [c for c in root.iter(f"{SVG}circle") if c.get("class") == "obstacle"]
    assert len(circles) == len(example["map"]["obstacles"])


def test_cli_reports_the_servers_error(live, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"bounds": {"x_min": 0, "x_max": 10, "y_min": 0, "y_max": 10},
                               "start": [1, 1], "goal": [12, 5]}))
    run = cli("plan", str(bad), "--url", live.url)
    assert run.returncode == 1
    assert "GOAL_OUTSIDE_MAP" in run.stderr and "map.goal" in run.stderr


def test_client_installs_alone_without_server_packages(tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=120)
    pip = subprocess.run([str(venv / "bin" / "pip"), "install", "-q",
                          str(ROOT / "clients" / "python")], capture_output=True, text=True,
                         timeout=300)
    assert pip.returncode == 0, pip.stderr
    probe = ("import sys, planner_client; "
             "banned = {'numpy', 'scipy', 'fastapi', 'pydantic', 'planner', 'service'}; "
             "print(sorted(banned & set(sys.modules)))")
    run = subprocess.run([str(venv / "bin" / "python"), "-c", probe], capture_output=True,
                         text=True, timeout=60, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "[]"
    listed = subprocess.run([str(venv / "bin" / "pip"), "list", "--format=freeze"],
                            capture_output=True, text=True, timeout=60).stdout.lower()
    assert "numpy" not in listed and "fastapi" not in listed
