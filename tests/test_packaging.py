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


def test_the_image_installs_the_redis_extra_and_builds_its_kernels_as_the_user():
    text = (ROOT / "Dockerfile").read_text()
    assert re.search(r'pip install .*"gwo-woa-planner\[redis\]"', text)
    assert "ENV" in text and "NUMBA_CACHE_DIR=/home/planner/.cache/numba" in text
    prepare = 'RUN python -c "from planner.runtime import prepare_process; prepare_process()"'
    assert prepare in text
    assert text.index("USER planner") < text.index(prepare), "kernels built as root"
    pyproject = (ROOT / "pyproject.toml").read_text()
    assert re.search(r'^redis = \["redis\[hiredis\]>=5', pyproject, re.M)


def test_compose_runs_redis_two_api_replicas_and_two_worker_nodes():
    import yaml

    services = yaml.safe_load((ROOT / "compose.yaml").read_text())["services"]
    assert "redis" in services
    apis = [s for s in services.values() if s.get("environment", {}).get("PLANNER_WORKERS") == "0"]
    workers = [s for s in services.values()
               if s.get("command") == ["python", "-m", "service.worker"]]
    assert len(apis) == 2 and len(workers) == 2
    for service in apis + workers:
        assert service["environment"]["PLANNER_REDIS_URL"].startswith("redis://redis:6379")
        assert service["environment"]["PLANNER_SHARED__REDIS_PREFIX"]


def test_package_data_ships_every_viewer_file_and_lua_script():
    import tomllib
    from fnmatch import fnmatch

    patterns = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"]["service"]
    service = ROOT / "service"
    # The viewer's files, and the shared mode's scripts (service/lua.py): a file left out
    # of the wheel would fail only once installed.
    data = [p for p in (service / "static").rglob("*") if p.is_file()]
    scripts = list(service.glob("*/lua/*.lua"))
    assert data and scripts
    files = [p.relative_to(service).as_posix() for p in data + scripts]
    missing = [f for f in files if not any(fnmatch(f, pat) and f.count("/") == pat.count("/")
                                           for pat in patterns)]
    assert missing == []


def test_ci_installs_the_browser_and_docker_and_turns_skips_into_failures():
    ci = (ROOT / ".ci" / "run").read_text()
    assert "PLANNER_REQUIRE_ALL=1" in ci
    assert "chromium" in ci and ".ci/container-base.sh" in ci
    assert "../shared" not in ci
