"""The docs stay true to the code: the command reference is the parsers' own, and every
link between the pages leads to a file that exists."""

import re
from pathlib import Path

import pytest

from garnet_viz.commands.reference import command_reference

TOP = Path(__file__).resolve().parent.parent
PAGES = [TOP / "README.md", TOP / "CHANGELOG.md", *sorted((TOP / "docs").rglob("*.md"))]
PAGES += sorted((TOP / "experiments").glob("*.md")) + [TOP / "checkpoints" / "README.md"]
PAGES += [TOP / "datasets" / "README.md", TOP / "ARCHITECTURE.md"]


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
    # the pattern, spelt so that this file does not match it itself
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


def test_every_option_of_every_command_has_a_help_text():
    import argparse

    from garnet_viz.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    missing = [
        f"{name} {'/'.join(action.option_strings) or action.dest}"
        for name, parser in sub.choices.items()
        for action in parser._actions
        if not isinstance(action, argparse._HelpAction) and not (action.help or "").strip()
    ]
    assert not missing, f"options without a help text: {missing}"


def test_the_command_reference_shows_defaults_as_a_user_types_them():
    page = command_reference()
    assert "| `--size SIZE` | `160x120` |" in page
    assert "| `--fold FOLD` | `1` |" in page
    assert "(160, 120)" not in page and "`[1]`" not in page


def github_anchors(page: Path) -> set[str]:
    """The anchors GitHub gives a Markdown page's headings (lower case, punctuation but
    hyphens dropped, spaces as hyphens; a repeated heading gets -1, -2, ...)."""
    anchors: set[str] = set()
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.DOTALL)
    for heading in re.findall(r"^#{1,6}\s+(.+?)\s*#*$", text, flags=re.MULTILINE):
        slug = re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")
        anchor, n = slug, 0
        while anchor in anchors:
            n += 1
            anchor = f"{slug}-{n}"
        anchors.add(anchor)
    return anchors


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(TOP)))
def test_every_link_anchor_names_a_heading_of_its_page(page):
    links = re.findall(r"\]\(([^)#\s]*)#([^)\s]+)\)", page.read_text())
    broken = [
        f"{target}#{anchor}"
        for target, anchor in links
        if "://" not in target
        and (page.parent / target if target else page).suffix == ".md"
        and (page.parent / target if target else page).exists()
        and anchor not in github_anchors(page.parent / target if target else page)
    ]
    assert not broken, f"{page.relative_to(TOP)} links to missing headings: {broken}"


def test_a_heading_anchor_is_the_one_github_makes(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("# Top\n## 6. The authors' published maps\n## Top\n```\n# not a heading\n```\n")
    assert github_anchors(page) == {"top", "6-the-authors-published-maps", "top-1"}


# Words of a development tracker, which a user of the tool has no use for.
TRACKER_WORDS = re.compile(r"\bissues?\b|\bbars?\b|\bbudgets?\b", re.IGNORECASE)
# What may remain: a link to a public tracker, and the interface's own bars (tqdm's
# progress bar in the terminal, the interval drawn as an error bar in a figure).
TRACKER_ALLOWED = re.compile(
    r"https?://[^\s)>\]]+/issues\b[^\s)>\]]*|\bprogress bars?\b|\berror bars?\b",
    re.IGNORECASE,
)


def tracker_words(text: str) -> list[str]:
    """The tracker words ``text`` holds once its allowed phrases are taken out."""
    return TRACKER_WORDS.findall(TRACKER_ALLOWED.sub("", text))


def package_texts(path: Path) -> list[tuple[int, str]]:
    """The prose of one package file a reader sees: a Python file's comments and strings
    (docstrings, help texts, messages), or the whole of a page, script or style sheet."""
    import io
    import tokenize

    if path.suffix != ".py":
        return list(enumerate(path.read_text().splitlines(), 1))
    prose = {tokenize.COMMENT, tokenize.STRING, getattr(tokenize, "FSTRING_MIDDLE", -1)}
    tokens = tokenize.generate_tokens(io.StringIO(path.read_text()).readline)
    return [(token.start[0], token.string) for token in tokens if token.type in prose]


def test_a_tracker_word_is_found_and_an_allowed_phrase_is_not():
    # spelt in parts, as above, so that this file does not itself say the words it tests
    sentence = "within the 30-minute " + "Bud" + "get; see " + "iss" + "ue 4"
    assert tracker_words(sentence) == ["Bud" + "get", "iss" + "ue"]
    assert tracker_words("a tqdm progress bar; https://github.com/o/r/issues/12") == []
    assert tracker_words("the sidebar and the budgeted issuer") == []


def test_no_page_speaks_of_issues_bars_or_budgets():
    found = [
        f"{page.relative_to(TOP)}:{n}: {words}"
        for page in PAGES
        for n, line in enumerate(page.read_text().splitlines(), 1)
        if (words := tracker_words(line))
    ]
    assert not found, f"tracker words on the pages: {found}"


def test_no_comment_docstring_or_help_text_of_the_package_speaks_of_issues_bars_or_budgets():
    files = [
        path
        for path in sorted((TOP / "garnet_viz").rglob("*"))
        if path.suffix in (".py", ".html", ".js", ".css")
    ]
    found = [
        f"{path.relative_to(TOP)}:{n}: {words}"
        for path in files
        for n, text in package_texts(path)
        if (words := tracker_words(text))
    ]
    assert not found, f"tracker words in the package: {found}"


def test_the_package_version_is_the_changelogs_newest():
    import re

    import garnet_viz

    versions = re.findall(
        r"^## \[(\d+\.\d+\.\d+)\] - \d{4}-\d{2}-\d{2}$",
        (TOP / "CHANGELOG.md").read_text(),
        flags=re.M,
    )
    pyproject = re.search(r'^version = "(.+)"$', (TOP / "pyproject.toml").read_text(), re.M)
    assert versions and versions[0] == garnet_viz.__version__ == pyproject.group(1)
