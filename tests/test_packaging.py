"""The README's commands, .ci/run and the Dockerfile tell the same story."""

from __future__ import annotations

import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = re.search(r"```sh\n(.*?)```", text, re.S).group(1)
    return [line for line in block.splitlines() if line.strip()]


def test_readme_starts_with_two_commands_and_ci_runs_the_second():
    run, test = readme_commands()
    assert run.startswith("python3 -m venv .venv") and run.endswith("python -m service")
    assert test.startswith("python3 -m venv .venv") and "pytest" in test
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert test in ci


def test_dockerfile_runs_the_readme_entry_point_as_non_root():
    text = (ROOT / "Dockerfile").read_text()
    cmd = json.loads(re.search(r"^CMD (\[.*\])$", text, re.M).group(1))
    run, _ = readme_commands()
    assert run.endswith(".venv/bin/" + " ".join(cmd))  # same module, venv vs image python
    user = re.findall(r"^USER (\S+)$", text, re.M)
    assert user and user[-1] not in ("root", "0")
    assert re.search(r"^EXPOSE 8000$", text, re.M)
    assert "HEALTHCHECK" in text and "/healthz" in text
    assert "PLANNER_HOST=0.0.0.0" in text
