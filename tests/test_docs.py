"""The README is a landing page, and every relative link and anchor of the Markdown pages resolves."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", ROOT / "REPRODUCTION.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
README_BYTES = 8192  # the landing page's budget (issue 24)


def slugs(markdown: str) -> set[str]:
    """GitHub's anchors of a page's headings: lower case, punctuation dropped, spaces as hyphens, repeats numbered."""
    seen: dict[str, int] = {}
    found = set()
    for heading in re.findall(r"^#{1,6}\s+(.+?)\s*#*\s*$", re.sub(r"(?ms)^```.*?^```", "", markdown), re.M):
        slug = re.sub(r"[^\w\- ]", "", heading.lower()).replace(" ", "-")
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        found.add(slug if n == 0 else f"{slug}-{n}")
    return found


def relative_links(page: Path) -> list[str]:
    """The page's links that point into the repository (no scheme), code blocks left out."""
    text = re.sub(r"(?ms)^```.*?^```", "", page.read_text())
    return [t for t in LINK.findall(text) if not re.match(r"[a-z]+:", t)]


def test_slugs_follow_githubs_rule():
    assert slugs("# The paper's statements: next to ours\n## A\n## A\n```\n# not a heading\n```\n") == {
        "the-papers-statements-next-to-ours", "a", "a-1"}


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_link_and_anchor_resolves(page: Path):
    assert relative_links(page) or page.name != "README.md", "the README links nowhere"
    for target in relative_links(page):
        path, _, anchor = target.partition("#")
        file = (page.parent / path).resolve() if path else page
        assert file.exists(), f"{page.name}: {target} points to a missing file"
        if anchor:
            assert file.suffix == ".md", f"{page.name}: {target} has an anchor into a non-Markdown file"
            assert anchor in slugs(file.read_text()), f"{page.name}: {target}: no such heading in {file.name}"


def test_readme_is_a_landing_page_that_links_every_docs_page():
    readme = ROOT / "README.md"
    assert readme.stat().st_size <= README_BYTES, f"README.md is {readme.stat().st_size} bytes, over {README_BYTES}"
    linked = {(ROOT / t.partition("#")[0]).resolve() for t in relative_links(readme)}
    unlinked = [p.name for p in PAGES if p.parent.name == "docs" and p.resolve() not in linked]
    assert not unlinked, f"docs pages the README does not link: {unlinked}"


def test_every_published_figure_is_shown_by_a_page():
    """A PNG in docs/figures that no page shows is a leftover (drawn from data no longer shipped): none may stay."""
    shown = {(page.parent / t.partition("#")[0]).resolve() for page in PAGES for t in relative_links(page)}
    figures = sorted((ROOT / "docs" / "figures").glob("*.png"))
    assert figures, "docs/figures holds no PNG"
    leftovers = [p.name for p in figures if p.resolve() not in shown]
    assert not leftovers, f"figures in docs/figures that no page shows: {leftovers}"
