"""Every relative link of the README and of docs/ resolves: ``[text](path)`` to a file or folder that exists, and
``[text](path#anchor)`` or ``[text](#anchor)`` into a Markdown page to one of its headings, by GitHub's rule for a
heading's anchor (lowercase; every character but letters, digits, ``_``, ``-`` and spaces dropped; spaces to
hyphens; a repeated heading gets ``-1``, ``-2``, ...). Web (``http(s)://``) and ``mailto:`` links are not followed;
code (fenced blocks and inline spans) is not read for links or headings."""

from __future__ import annotations

import re
import unicodedata
from functools import cache
from pathlib import Path
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]

FENCE = re.compile(r"^ {0,3}(`{3,}|~{3,})")
CODE_SPAN = re.compile(r"(`+)(?!`)(?:(?!\n[ \t]*\n).)*?(?<!`)\1(?!`)", re.DOTALL)
# [text](target) and ![alt](target); the text may hold one level of brackets and run over lines, the target may
# have a "title"
LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*(<[^>]*>|[^\s()]+)(?:\s+(?:\"[^\"]*\"|'[^']*'))?\s*\)")
HEADING = re.compile(r"^ {0,3}(#{1,6})[ \t]+(.*?)(?:[ \t]+#+)?[ \t]*$")
HTML_ANCHOR = re.compile(r"<a\s+(?:name|id)=\"([^\"]+)\"")
EXTERNAL = re.compile(r"^(?:[a-z][a-z0-9+.-]*:|//)", re.IGNORECASE)  # http:, https:, mailto:, ... and //host


def prose(text: str) -> str:
    """The page with the lines of its fenced code blocks emptied (so line numbers stay) and its inline code spans
    blanked (a span ends within its paragraph)."""
    lines, fence = [], None
    for line in text.splitlines():
        opening = FENCE.match(line)
        if fence:
            if (
                opening
                and opening.group(1)[0] == fence[0]
                and len(opening.group(1)) >= len(fence)
                and not line.strip().lstrip(fence[0])
            ):
                fence = None
            lines.append("")
            continue
        if opening:
            fence = opening.group(1)
            lines.append("")
            continue
        lines.append(line)
    return CODE_SPAN.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), "\n".join(lines))


def slug(heading: str) -> str:
    """GitHub's anchor for a heading's text: Markdown (links, code marks, emphasis) reduced to its words first."""
    text = re.sub(r"!?\[((?:[^\[\]]|\[[^\[\]]*\])*)\]\([^)]*\)", r"\1", heading)  # a link: its text
    text = re.sub(r"<[^>]+>", "", text).lower()  # inline HTML
    kept = "".join(c for c in text if c in " -_" or unicodedata.category(c)[0] in "LNM")
    return kept.replace(" ", "-")


@cache
def anchors(page: Path) -> frozenset[str]:
    found: set[str] = set()
    counts: dict[str, int] = {}
    text = page.read_text(encoding="utf-8")
    for line, blanked in zip(text.splitlines(), prose(text).splitlines()):
        found.update(HTML_ANCHOR.findall(blanked))
        match = HEADING.match(line) if blanked.strip() else None  # a heading's code marks are kept for its slug
        if match:
            base = slug(match.group(2))
            n = counts.get(base, 0)
            counts[base] = n + 1
            found.add(base if n == 0 else f"{base}-{n}")
    return frozenset(found)


def links(page: Path) -> list[tuple[int, str]]:
    """(line number, target) of every link on the page that is not in code."""
    text = prose(page.read_text(encoding="utf-8"))
    return [(text.count("\n", 0, m.start()) + 1, m.group(1).strip("<>")) for m in LINK.finditer(text)]


def problem(page: Path, target: str, root: Path = ROOT) -> str | None:
    """What is wrong with a link from ``page`` to ``target``, or None (also for a link that is not followed)."""
    if EXTERNAL.match(target):
        return None
    path, _, anchor = target.partition("#")
    destination = (page.parent / unquote(path)).resolve() if path else page
    if not destination.exists():
        return f"{path} does not exist"
    if root not in destination.parents and destination != root:
        return f"{path} is outside the repository"
    if anchor and destination.suffix == ".md" and destination.is_file() and unquote(anchor) not in anchors(destination):
        return f"no heading of {destination.relative_to(root)} has the anchor #{anchor}"
    return None


def test_the_pages_are_found():
    names = {p.relative_to(ROOT).as_posix() for p in PAGES}
    assert {"README.md", "docs/index.md", "docs/getting-started.md", "docs/experiments/command-times.md"} <= names


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_resolves(page: Path):
    broken = [
        f"{page.relative_to(ROOT)}:{number}: ({target}): {why}"
        for number, target in links(page)
        if (why := problem(page, target))
    ]
    assert not broken, "\n".join(broken)


def test_the_index_links_every_page():
    """A link check is only as good as what links: every page of docs/ is reachable from the index."""
    index = ROOT / "docs" / "index.md"
    linked = {(index.parent / t.partition("#")[0]).resolve() for _, t in links(index) if not EXTERNAL.match(t)}
    pages = {p for p in (ROOT / "docs").rglob("*.md") if p != index}
    assert not sorted(p.name for p in pages - linked)


def test_the_slugs_follow_githubs_rule():
    assert slug("Getting started with `gama`") == "getting-started-with-gama"
    assert slug("Defaults (`GamaConfig`) and where they come from") == "defaults-gamaconfig-and-where-they-come-from"
    assert slug("Theorems 1–2: the audit") == "theorems-12-the-audit"  # an en dash is punctuation, dropped
    assert slug("`average_restarts_within`, *in* [the records](x.md)") == "average_restarts_within-in-the-records"
    assert slug("Pen↔cart's ground truth") == "pencarts-ground-truth"


def test_the_check_sees_broken_links(tmp_path: Path):
    root = tmp_path / "repo"
    root.mkdir()
    (tmp_path / "outside.md").write_text("# Outside\n")
    (root / "b.md").write_text("# Title\n\n## Same\n\n## Same\n\n```\n# not a heading\n[x](missing.md)\n```\n")
    page = root / "a.md"
    page.write_text(
        "see [b](b.md#same-1), [c](c.md), [t](b.md#not-a-heading), `[d](d.md)`, [w](https://x.y/z),\n"
        "[up](../outside.md), [self](#nowhere), ![img](b.md), [over\ntwo lines](b.md#title)\n"
    )
    found = {target: problem(page, target, root) for _, target in links(page)}
    assert found == {
        "b.md#same-1": None,
        "c.md": "c.md does not exist",
        "b.md#not-a-heading": "no heading of b.md has the anchor #not-a-heading",
        "https://x.y/z": None,
        "../outside.md": "../outside.md is outside the repository",
        "#nowhere": "no heading of a.md has the anchor #nowhere",
        "b.md": None,
        "b.md#title": None,
    }
    assert links(root / "b.md") == []  # a link in a code block is not read
