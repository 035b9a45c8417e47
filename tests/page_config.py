"""The settings a served page carries, read as page.js reads them: the JSON text of its one
``<script type="application/json" id="config">`` element."""

from __future__ import annotations

import json
from html.parser import HTMLParser


class _Scripts(HTMLParser):
    """Every ``<script>`` element of a page: its attributes and its text."""

    def __init__(self) -> None:
        super().__init__()
        self.scripts: list[tuple[dict, str]] = []
        self._open: dict | None = None

    def handle_starttag(self, tag: str, attrs: list) -> None:
        if tag == "script":
            self._open = dict(attrs)
            self.scripts.append((self._open, ""))

    def handle_data(self, data: str) -> None:
        if self._open is not None:
            self.scripts[-1] = (self._open, self.scripts[-1][1] + data)

    def handle_endtag(self, tag: str) -> None:
        if tag == "script":
            self._open = None


def page_scripts(html: str | bytes) -> list[tuple[dict, str]]:
    """The page's script elements, in order, as a browser's parser splits them."""
    parser = _Scripts()
    parser.feed(html.decode() if isinstance(html, bytes) else html)
    parser.close()
    return parser.scripts


def page_config(html: str | bytes) -> dict:
    """The page's settings (the page has exactly one such element, of JSON)."""
    found = [text for attrs, text in page_scripts(html) if attrs.get("id") == "config"]
    assert len(found) == 1, f"{len(found)} settings elements"
    return json.loads(found[0])
