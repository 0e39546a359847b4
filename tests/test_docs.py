"""The documentation: generated tables match the code, the README's verdict is the report's, links resolve."""

from __future__ import annotations

import re
from pathlib import Path

from baselines.doctables import TABLES, field_docs
from sweep_env.config import SweepConfig

ROOT = Path(__file__).resolve().parent.parent


def test_generated_tables_are_what_the_code_writes_now():
    for name, make in TABLES.items():
        assert (ROOT / "docs" / "generated" / name).read_text() == make(), (
            f"docs/generated/{name} is stale: run python -m baselines.doctables docs/generated"
        )


def test_every_keyword_has_a_row_and_a_meaning():
    table = TABLES["keywords.md"]()
    docs = field_docs(SweepConfig)
    for f in SweepConfig.__dataclass_fields__.values():
        if f.init:
            assert f"| `{f.name}` |" in table
            assert docs.get(f.name), f"SweepConfig.{f.name} has no docstring: the keyword table needs one"
    assert "| `theta` | `1.0` | Eq. (2)" in table


def test_readme_is_short_and_quotes_the_reports_verdict():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 150
    verdict = (ROOT / "docs" / "verdict.md").read_text().strip()
    first_screen = "\n".join(readme.splitlines()[:40])
    assert verdict and verdict in first_screen
    assert "python3.11 -m venv .venv" in first_screen and "pytest -q" in first_screen


def test_readme_links_resolve():
    readme = (ROOT / "README.md").read_text()
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", readme):
        if not target.startswith("http"):
            assert (ROOT / target).exists(), target


def test_the_link_checker_finds_a_missing_page_and_a_missing_anchor(tmp_path):
    import importlib.util

    spec = importlib.util.spec_from_file_location("check_links", ROOT / ".ci" / "check_links.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    (tmp_path / "sub").mkdir()
    (tmp_path / "index.html").write_text(
        '<a href="sub/page.html#there">ok</a> <a href="sub/page.html#gone">no anchor</a> '
        '<img src="missing.png"> <a href="https://example.org/x">external</a> <a href="#top" id="top">self</a>'
    )
    (tmp_path / "sub" / "page.html").write_text('<h1 id="there">t</h1><a href="../index.html#top">back</a>')
    assert mod.broken_links(tmp_path) == [
        "index.html: sub/page.html#gone (no anchor #gone)",
        "index.html: missing.png (no such file)",
    ]
