"""The README, docs/, tests/bench/README.md and the Lua scripts' READMEs: the generated
configuration page is current, every relative link (and anchor) points at something that
exists, and the benchmarks' README names every benchmark."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "tests" / "bench"
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), BENCH / "README.md",
         *sorted((ROOT / "service").glob("*/lua/README.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def gen_config():
    spec = importlib.util.spec_from_file_location("gen_config", ROOT / "docs" / "gen_config.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def prose(text: str) -> str:
    """The text without fenced code blocks or inline code."""
    text = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
    return re.sub(r"`[^`\n]*`", "", text)


def anchors(page: Path) -> set[str]:
    """GitHub's ids for the page's headings."""
    ids = set()
    for title in re.findall(r"^#+ (.+)$", prose(page.read_text()), re.M):
        slug = re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")
        ids.add(slug)
    return ids


def test_the_configuration_page_is_generated_from_the_settings():
    module = gen_config()
    assert (ROOT / "docs" / "configuration.md").read_text() == module.render(), (
        "docs/configuration.md is out of date: run python docs/gen_config.py")


def test_the_configuration_page_names_every_setting_with_a_description():
    from service.settings import variables

    module = gen_config()
    text = (ROOT / "docs" / "configuration.md").read_text()
    for env, group, name, field in variables():
        path = f"{group}.{name}" if group else name
        assert f"| `{env}` | `{path}` |" in text
        assert module.describe(path, field).strip(". ")


def test_the_api_page_tells_every_setting_s_name_before_0_3_0():
    from service.settings import variables

    text = (ROOT / "docs" / "api.md").read_text()
    section = text[text.index("## Settings renamed in 0.3.0"):]
    for env, group, name, _ in variables():
        if group:
            assert f"| `PLANNER_{name.upper()}` | `{env}` |" in section, env


def test_every_relative_link_resolves():
    broken = []
    for page in PAGES:
        for target in LINK.findall(prose(page.read_text())):
            if re.match(r"[a-z]+:", target):
                continue  # http:, https:, mailto:
            path, _, anchor = target.partition("#")
            dest = (page.parent / path).resolve() if path else page
            if not dest.exists():
                broken.append(f"{page.relative_to(ROOT)}: {target}")
            elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
                broken.append(f"{page.relative_to(ROOT)}: {target} (no such heading)")
    assert broken == []


def test_every_docs_page_is_linked_from_the_readme():
    readme = (ROOT / "README.md").read_text()
    for page in (ROOT / "docs").glob("*.md"):
        assert f"(docs/{page.name})" in readme, page.name


def test_the_benchmarks_readme_names_every_benchmark_and_the_entry_point_lists_them():
    from tests.bench.__main__ import benchmarks

    table = (BENCH / "README.md").read_text()
    listed = benchmarks()
    assert set(listed) == {p.stem.removeprefix("bench_") for p in BENCH.glob("bench_*.py")}
    for name, summary in listed.items():
        assert f"| `{name}` |" in table, name
        assert summary, f"bench_{name}.py has no docstring"
