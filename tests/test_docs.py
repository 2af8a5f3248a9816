"""The Markdown pages' relative links: every file they name exists, every #anchor is a heading."""

import functools
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").rglob("*.md"))]
LINK = re.compile(r"\]\(([^)\s]+)\)")
FENCE = re.compile(r"```.*?```", re.S)


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces as hyphens."""
    text = heading.replace("`", "").replace("*", "").strip().lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


@functools.cache  # many links name the same page
def anchors(page: Path) -> set[str]:
    """The anchors of a page's headings, repeated headings numbered as GitHub numbers them."""
    seen: dict[str, int] = {}
    out = set()
    for line in FENCE.sub("", page.read_text()).splitlines():
        m = re.match(r"#{1,6} (.*)", line)
        if m:
            s = slug(m.group(1))
            n = seen.get(s, 0)
            seen[s] = n + 1
            out.add(s if n == 0 else f"{s}-{n}")
    return out


def broken_links(page: Path) -> list[str]:
    bad = []
    for m in LINK.finditer(FENCE.sub("", page.read_text())):
        target = m.group(1)
        if re.match(r"[a-z]+:", target):  # https:, mailto:
            continue
        path, _, frag = target.partition("#")
        dest = (page.parent / path) if path else page
        if not dest.exists():
            bad.append(f"{target} (no such file)")
        elif frag and dest.suffix == ".md" and frag not in anchors(dest):
            bad.append(f"{target} (no such heading)")
    return bad


def test_slug_follows_github():
    assert slug("Version 3 of the shelf: the slip monitor on") == (
        "version-3-of-the-shelf-the-slip-monitor-on"
    )
    assert (
        slug("`rc-bullet nominal --task T`, 200 episodes")
        == "rc-bullet-nominal---task-t-200-episodes"
    )


def test_a_missing_file_and_heading_are_found(tmp_path):
    page = tmp_path / "a.md"
    page.write_text("# Top\n\n[ok](#top) [gone](b.md) [no](#nowhere)\n```\n[fenced](c.md)\n```\n")
    assert broken_links(page) == ["b.md (no such file)", "#nowhere (no such heading)"]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page):
    bad = broken_links(page)
    assert not bad, f"{page.relative_to(ROOT)}: broken links {bad}"


def test_the_cli_reference_page_is_the_parsers(monkeypatch):
    # docs/cli.md is generated (tools/gen_cli_docs.py); a changed option must regenerate it
    monkeypatch.setenv("COLUMNS", "100")
    from rc_bullet.cli import reference_markdown

    page = (ROOT / "docs" / "cli.md").read_text()
    assert page == reference_markdown(), "docs/cli.md is stale: run python tools/gen_cli_docs.py"
