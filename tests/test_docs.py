"""The docs: the README stays a README, the pages written from the code are what the code writes, no page
names a commit, and the MkDocs site builds in strict mode (a broken link fails) without loading anything from
another host."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tools import gendocs
from tools.cli_errors import CASES, argv, shown
from tools.results_page import OUTPUT_HEADING, write_output

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / "docs"
RUN_MAKE_DOCS = "run `make docs` and commit the page"


def test_the_readme_is_at_most_200_lines_and_its_links_resolve():
    text = (REPO / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    targets = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    assert targets, "the README links to its docs pages"
    missing = [t for t in targets if not t.startswith("http") and not (REPO / t).exists()]
    assert not missing, f"README.md links to missing files: {missing}"


def test_the_settings_page_is_what_settings_writes():
    assert gendocs.SETTINGS_PAGE.read_text() == gendocs.settings_page(), f"docs/operations/settings.md: {RUN_MAKE_DOCS}"


def test_the_settings_page_names_every_field_with_its_variable_and_default():
    from service.settings import Settings

    page = gendocs.SETTINGS_PAGE.read_text()
    for name, field in Settings.model_fields.items():
        assert f"`HOPPER_{name.upper()}`" in page or f"`{name.upper()}`" in page, name
        assert field.description, f"Settings.{name} has no description for its docs row"
    row = next(line for line in page.splitlines() if line.startswith("| `HOPPER_MAX_JOB_SOLVES`"))
    assert "| int |" in row and "| `1000000` |" in row and "| >= 1 |" in row


def test_the_errors_page_has_one_row_per_case_in_order():
    # Each row's answer is checked against the running CLI in tests/service/cli/test_errors.py; here the page's
    # frame and its list of commands, so that a case added, dropped or reordered fails too.
    page = gendocs.ERRORS_PAGE.read_text()
    rows = gendocs.table_rows(page)
    assert page == gendocs.render_errors(rows), f"docs/usage/errors.md: {RUN_MAKE_DOCS}"
    folder = Path("/placeholder")
    commands = [shown(" ".join(["hopper", *argv(args, folder)]), folder) for args, _, _ in CASES]
    assert [r.split(" | ")[0].removeprefix("| `").removesuffix("`").replace("\\|", "|") for r in rows] == commands, \
        f"docs/usage/errors.md: {RUN_MAKE_DOCS}"


HEX = re.compile(r"\b[0-9a-f]{7,40}\b")


def commit_words(text: str) -> list[str]:
    """The words of a text that name a commit of this repository."""
    found = []
    for word in set(HEX.findall(text)):
        res = subprocess.run(["git", "-C", str(REPO), "cat-file", "-e", f"{word}^{{commit}}"], capture_output=True)
        if res.returncode == 0:
            found.append(word)
    return sorted(found)


@pytest.fixture(scope="module")
def git_checkout():
    if shutil.which("git") is None or not (REPO / ".git").exists():
        pytest.skip("not a git checkout")


def test_the_commit_check_finds_a_commit(git_checkout):
    head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short=8", "HEAD"], capture_output=True,
                          text=True, check=True).stdout.strip()
    assert commit_words(f"as of {head}, not deadbeefcafe") == [head]


def test_no_docs_page_names_a_commit(git_checkout):
    named = {str(p.relative_to(REPO)): words for p in [REPO / "README.md", *DOCS.rglob("*.md")]
             if (words := commit_words(p.read_text()))}
    assert not named, f"say what changed, not which commit: {named}"


def build(config: Path, site: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}  # Material's banner about its successor, on every build
    return subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(config), "-d", str(site)],
                          capture_output=True, text=True, cwd=config.parent, env=env)


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    res = build(REPO / "mkdocs.yml", out)
    assert res.returncode == 0, res.stderr
    return out


def test_the_site_builds_strict_with_every_page(site):
    built = {p.relative_to(site).with_suffix(".md") for p in site.rglob("*.html")
             if p.relative_to(site).parts[0] not in ("assets", "search")}
    pages = {p.relative_to(DOCS) for p in DOCS.rglob("*.md")}
    assert pages <= built, pages - built
    api = (site / "design" / "api.html").read_text()
    assert "StatePropagator" in api and "SpaceInformation" in api, "mkdocstrings rendered the parts"


# What a page would fetch from elsewhere: a script, a stylesheet or font, an image, a CSS url(...).
LOADS = re.compile(r"""<(?:script|img|iframe|source)[^>]*\ssrc=["'](https?:)?//|<link[^>]*\shref=["'](https?:)?//"""
                   r"""|url\(["']?(https?:)?//|@import\s+["'](https?:)?//""", re.I)


def test_the_site_loads_nothing_from_another_host(site):
    offenders = {}
    for path in site.rglob("*"):
        if path.suffix in (".html", ".css", ".js") and path.is_file():
            text = path.read_text(errors="replace")
            if LOADS.search(text) or "fonts.googleapis" in text or "fonts.gstatic" in text:
                offenders[str(path.relative_to(site))] = (LOADS.search(text) or re.search("fonts.g", text)).group(0)
    assert not offenders, offenders


def test_the_load_check_sees_a_web_font():
    assert LOADS.search('<link rel="stylesheet" href="https://fonts.googleapis.com/css?family=Roboto">')
    assert LOADS.search('<script src="//cdn.example/x.js"></script>')
    assert not LOADS.search('<a href="https://squidfunk.github.io/mkdocs-material/">Material</a>')


def test_a_broken_link_fails_the_strict_build(tmp_path):
    config = yaml.safe_load((REPO / "mkdocs.yml").read_text())
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "index.md").write_text("# Home\n\nSee [the missing page](missing.md).\n")
    config.update(nav=["index.md"], plugins=["search"], docs_dir="docs")
    (tmp_path / "mkdocs.yml").write_text(yaml.safe_dump(config))
    res = build(tmp_path / "mkdocs.yml", tmp_path / "site")
    assert res.returncode != 0 and "missing.md" in res.stderr, res.stderr


def test_a_bench_rewrites_its_output_and_keeps_the_notes(tmp_path):
    page = tmp_path / "plan.md"
    page.write_text("# Planning\n\nNotes a person wrote.\n\n## The bench's output\n\nold table\n")
    write_output("plan", "## one run\n\n| a |\n|---|\n| 1 |\n", title="Planning", folder=tmp_path)
    assert page.read_text() == ("# Planning\n\nNotes a person wrote.\n\n## The bench's output\n\n"
                                "### one run\n\n| a |\n|---|\n| 1 |\n")
    write_output("new", "machine: x", title="A new bench", folder=tmp_path)
    assert (tmp_path / "new.md").read_text() == "# A new bench\n\n## The bench's output\n\nmachine: x\n"


def test_every_results_page_ends_with_its_bench_output():
    # The placeholders (one line, written by their branches) are the only pages without one yet.
    pages = [p for p in (DOCS / "results").glob("*.md") if p.name != "index.md" and len(p.read_text().splitlines()) > 1]
    assert len(pages) >= 19
    for p in pages:
        assert p.read_text().count(OUTPUT_HEADING) == 1, p.name
