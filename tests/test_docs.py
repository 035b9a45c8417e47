"""The docs stay true to the code: the command reference is the parsers' own, and every
link between the pages leads to a file that exists."""

import re
from pathlib import Path

import pytest

from garnet_viz.commands.reference import command_reference

TOP = Path(__file__).resolve().parent.parent
PAGES = [TOP / "README.md", TOP / "CHANGELOG.md", *sorted((TOP / "docs").rglob("*.md"))]
PAGES += sorted((TOP / "experiments").glob("*.md")) + [TOP / "checkpoints" / "README.md"]


def test_the_committed_command_reference_is_the_parsers():
    committed = (TOP / "docs" / "reference" / "commands.md").read_text()
    assert committed == command_reference(), (
        "docs/reference/commands.md is stale: "
        "python -m garnet_viz.commands.reference > docs/reference/commands.md"
    )


def test_a_new_option_changes_the_command_reference(monkeypatch):
    from garnet_viz.commands import index

    before = command_reference()
    add_arguments = index.add_arguments

    def with_one_more(parser):
        add_arguments(parser)
        parser.add_argument("--colour", default="red", help="a new option")

    monkeypatch.setattr(index, "add_arguments", with_one_more)
    after = command_reference()
    assert after != before
    assert "| `--colour COLOUR` | `red` | a new option |" in after


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(TOP)))
def test_every_relative_link_leads_to_a_file(page):
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text())
    missing = [link for link in links if "://" not in link and not (page.parent / link).exists()]
    assert not missing, f"{page.relative_to(TOP)} links to missing files: {missing}"


def test_the_repository_speaks_of_dates_and_commits_not_development_sessions():
    # the grep, spelt so that this file does not match it itself
    words = re.compile(r"sessions? [0-9]|" + "develop" + "ment session", re.IGNORECASE)
    found = [
        f"{path.relative_to(TOP)}:{n}"
        for folder in ("docs", "garnet_viz", "tests", "experiments")
        for path in sorted((TOP / folder).rglob("*"))
        if path.suffix in (".md", ".py", ".html")
        for n, line in enumerate(path.read_text().splitlines(), 1)
        if words.search(line)
    ]
    found += [
        f"README.md:{n}"
        for n, line in enumerate(PAGES[0].read_text().splitlines(), 1)
        if words.search(line)
    ]
    assert not found
