"""CI check of the built site: every page renders as its markdown says.

`mkdocs build --strict` lets an unrecognised code fence through, and the page then shows as raw text from it
on. So for each docs/*.md page, its built HTML must hold every heading of the markdown (outside fenced blocks)
as an <h1>-<h6> of the same level and text, a <pre> block for every fenced block, and no ``` as text.

    mkdocs build --strict --site-dir SITE && python .ci/check_docs.py SITE
"""

from __future__ import annotations

import re
import sys
from html.parser import HTMLParser
from pathlib import Path

import markdown  # mkdocs' own markdown library (the docs extra): a heading's inline markup rendered as mkdocs does

ROOT = Path(__file__).resolve().parents[1]
HEADING = re.compile(r"^(#{1,6})\s+(.+?)(?:\s+#+)?\s*$")
FENCE = "```"


class PageText(HTMLParser):
    """An HTML page's headings (level, text, without the permalink), its <pre> blocks and its text outside them."""

    def __init__(self) -> None:
        super().__init__()
        self.headings: list[tuple[int, str]] = []
        self.pre_blocks = 0
        self.prose: list[str] = []
        self._heading: tuple[int, list[str]] | None = None
        self._pre_depth = 0
        self._skip_depth = 0  # inside a heading's permalink, a <script> or a <style>

    def handle_starttag(self, tag: str, attrs: list) -> None:
        if tag in ("script", "style") or (tag == "a" and ("class", "headerlink") in attrs) or self._skip_depth:
            self._skip_depth += 1
        elif re.fullmatch(r"h[1-6]", tag):
            self._heading = (int(tag[1]), [])
        elif tag == "pre":
            self.pre_blocks += self._pre_depth == 0
            self._pre_depth += 1

    def handle_endtag(self, tag: str) -> None:
        if self._skip_depth:
            self._skip_depth -= 1
        elif self._heading is not None and tag == f"h{self._heading[0]}":
            self.headings.append((self._heading[0], squeeze("".join(self._heading[1]))))
            self._heading = None
        elif tag == "pre":
            self._pre_depth -= 1

    def handle_data(self, data: str) -> None:
        if self._skip_depth:
            return
        if self._heading is not None:
            self._heading[1].append(data)
        if not self._pre_depth:
            self.prose.append(data)


def squeeze(text: str) -> str:
    return " ".join(text.split())


def plain_text(html: str) -> str:
    page = PageText()
    page.feed(html)
    return squeeze("".join(page.prose))


def markdown_outline(text: str) -> tuple[list[tuple[int, str]], int]:
    """The (level, plain text) of each heading outside fenced blocks, and the number of fenced blocks."""
    headings, fences, fenced = [], 0, False
    for line in text.splitlines():
        if line.lstrip().startswith(FENCE):
            fenced = not fenced
            fences += fenced
        elif not fenced and (match := HEADING.match(line)):
            headings.append((len(match[1]), plain_text(markdown.markdown(match[2]))))
    return headings, fences


def page_problems(name: str, source: str, html: str) -> list[str]:
    """What of ``source`` (a page's markdown) its built ``html`` does not show as it should."""
    headings, fences = markdown_outline(source)
    page = PageText()
    page.feed(html)
    problems = [
        f"{name}: heading {'#' * level} {text!r} is not a heading of the page"
        for level, text in headings
        if (level, text) not in page.headings
    ]
    if page.pre_blocks < fences:
        problems.append(f"{name}: {fences} fenced blocks, but the page shows {page.pre_blocks} code blocks")
    if FENCE in "".join(page.prose):
        problems.append(f"{name}: a {FENCE} fence shows as text (an info string mkdocs does not recognise?)")
    return problems


def built_page(site: Path, page: Path) -> Path:
    """Where mkdocs (directory URLs) writes ``docs/<page>.md``."""
    return site / "index.html" if page.stem == "index" else site / page.stem / "index.html"


def site_problems(site: Path, docs: Path = ROOT / "docs") -> list[str]:
    problems = []
    for page in sorted(docs.glob("*.md")):
        html = built_page(site, page)
        if not html.is_file():
            problems.append(f"{page.name}: not built ({html} is missing)")
            continue
        problems += page_problems(page.name, page.read_text(), html.read_text())
    return problems


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__.strip().splitlines()[-1].strip(), file=sys.stderr)
        return 2
    problems = site_problems(Path(argv[0]))
    for problem in problems:
        print(problem, file=sys.stderr)
    if not problems:
        print(f"docs ok: every heading and code block of docs/*.md renders in {argv[0]}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
