"""The docs' links hold: every relative link and ``#anchor`` in README.md, CONTRIBUTING.md and docs/,
and every ``docs/<file>.md#<anchor>`` pointer in a docstring or comment of the code, resolves.

Anchors follow GitHub's rule for headings (lower-case; punctuation dropped except ``-`` and ``_``;
each space a ``-``; a repeated heading gets ``-1``, ``-2``, ...); ``<a id="...">`` / ``<a name="...">``
count too. Links into code blocks and inline code are not links. No network: web links are skipped.
"""

from __future__ import annotations

import io
import re
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
MARKDOWN = sorted(
    [ROOT / "README.md", ROOT / "CONTRIBUTING.md", *(ROOT / "docs").rglob("*.md")],
    key=lambda p: str(p),
)
CODE_DIRS = ("sim", "learning", "server")

FENCE = re.compile(r"^\s*(```|~~~)")
HEADING = re.compile(r"^ {0,3}(#{1,6})\s+(.*?)\s*#*\s*$")
HTML_ANCHOR = re.compile(r"""<a\s+[^>]*?(?:id|name)\s*=\s*["']([^"']+)["']""", re.IGNORECASE)
INLINE_CODE = re.compile(r"(`+)(?:(?!\1).)+?\1")
INLINE_LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]*)>?(?:\s+[\"'(][^)]*)?\)")
REFERENCE_DEF = re.compile(r"^ {0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s.*)?$")
CODE_POINTER = re.compile(r"docs/([\w./-]+?\.md)(?:#([\w-]+))?")
SCHEMES = re.compile(r"^[a-z][a-z0-9+.-]*:", re.IGNORECASE)


def github_slug(heading: str) -> str:
    """The anchor GitHub gives a heading with this Markdown text (before duplicate numbering)."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # links and images: their text
    text = re.sub(r"<[^>]+>", "", text)  # inline HTML
    text = text.replace("`", "").replace("*", "")  # code and emphasis marks (not their text)
    text = text.strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def prose_lines(markdown: str) -> list[tuple[int, str]]:
    """(line number, line) of the Markdown outside fenced code blocks."""
    lines, in_fence, fence = [], False, ""
    for number, line in enumerate(markdown.splitlines(), start=1):
        match = FENCE.match(line)
        if match and (not in_fence or match.group(1) == fence):
            in_fence, fence = not in_fence, match.group(1)
            continue
        if not in_fence:
            lines.append((number, line))
    return lines


def anchors(markdown: str) -> set[str]:
    """Every anchor a page has: its headings' slugs (numbered when repeated) and its HTML anchors."""
    found: set[str] = set()
    seen: dict[str, int] = {}
    for _, line in prose_lines(markdown):
        heading = HEADING.match(line)
        if heading:
            slug = github_slug(heading.group(2))
            count = seen.get(slug, 0)
            seen[slug] = count + 1
            found.add(slug if count == 0 else f"{slug}-{count}")
        found.update(HTML_ANCHOR.findall(line))
    return found


def links(markdown: str) -> list[tuple[int, str]]:
    """(line number, target) of every inline link, image and reference definition outside code."""
    out = []
    for number, line in prose_lines(markdown):
        definition = REFERENCE_DEF.match(line)
        if definition:
            out.append((number, definition.group(1)))
            continue
        for target in INLINE_LINK.findall(INLINE_CODE.sub("", line)):
            out.append((number, target))
    return out


_ANCHORS: dict[Path, set[str]] = {}


def anchors_of(path: Path) -> set[str]:
    if path not in _ANCHORS:
        _ANCHORS[path] = anchors(path.read_text(encoding="utf-8"))
    return _ANCHORS[path]


def broken(source: Path, target: str, base: Path) -> str | None:
    """Why ``target`` (a link in ``source``, relative to ``base``) does not resolve; None if it does."""
    if not target or SCHEMES.match(target) or target.startswith("//"):
        return None  # a web link (not checked: no network) or an empty one
    path_part, _, anchor = target.partition("#")
    path = source if not path_part else (base / path_part).resolve()
    if path_part and not path.exists():
        return f"{target}: no file {shown(path)}"
    if anchor and path.suffix == ".md" and path.is_file() and anchor not in anchors_of(path):
        return f"{target}: no heading with anchor #{anchor} in {shown(path)}"
    return None


def shown(path: Path) -> str:
    """``path`` relative to the repository where it is inside it."""
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def code_pointers() -> list[tuple[str, int, str, str | None]]:
    """(file, line, docs file, anchor) of every ``docs/<file>.md[#anchor]`` in the code's docstrings,
    strings and comments."""
    found = []
    for package in CODE_DIRS:
        for path in sorted((ROOT / package).rglob("*.py")):
            source = path.read_text(encoding="utf-8")
            tokens = tokenize.generate_tokens(io.StringIO(source).readline)
            for token in tokens:
                if token.type not in (tokenize.COMMENT, tokenize.STRING):
                    continue
                for match in CODE_POINTER.finditer(token.string):
                    line = token.start[0] + token.string.count("\n", 0, match.start())
                    found.append((str(path.relative_to(ROOT)), line, match.group(1), match.group(2)))
    return found


# --- the rules themselves ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("heading", "slug"),
    [
        ("What the paper leaves open", "what-the-paper-leaves-open"),
        ("How the gait's gains were chosen", "how-the-gaits-gains-were-chosen"),
        ("Reward eq. (9)", "reward-eq-9"),
        ("`reproduce` and `sweep` are aliases", "reproduce-and-sweep-are-aliases"),
        (
            "9. The policy acts on s1 averaged over the last 0.5 s",
            "9-the-policy-acts-on-s1-averaged-over-the-last-05-s",
        ),
        ("13. Probed, not adopted: a slower delta baseline", "13-probed-not-adopted-a-slower-delta-baseline"),
        ("`learner.s1_clip` and *s1*", "learners1_clip-and-s1"),
        ("A [linked](x.md) heading", "a-linked-heading"),
        ("+-15 deg", "-15-deg"),
    ],
)
def test_github_slug(heading, slug):
    assert github_slug(heading) == slug


def test_anchors_number_repeated_headings_and_skip_code_blocks():
    page = '# Top\n\n## Notes\n\n```sh\n# not a heading\n```\n\n## Notes\n\n<a id="custom"></a>\n'
    assert anchors(page) == {"top", "notes", "notes-1", "custom"}


def test_links_found_outside_code_only():
    page = (
        "See [a](a.md#x), ![img](img/p.png) and [web](https://example.org).\n"
        "Not `[code](nowhere.md)`.\n```\n[fenced](nowhere.md)\n```\n[ref]: b.md\n"
    )
    assert [t for _, t in links(page)] == ["a.md#x", "img/p.png", "https://example.org", "b.md"]


def test_a_broken_link_and_a_broken_anchor_are_caught(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("# Here\n\n## Also here\n")
    assert broken(page, "#also-here", tmp_path) is None
    assert broken(page, "page.md#here", tmp_path) is None
    assert broken(page, "https://example.org/missing", tmp_path) is None
    assert "no heading" in broken(page, "#not-here", tmp_path)
    assert "no heading" in broken(page, "page.md#nowhere", tmp_path)
    assert "no file" in broken(page, "missing.md", tmp_path)


# --- the docs as they are ----------------------------------------------------------------------------


def test_the_docs_are_there():
    names = {str(p.relative_to(ROOT)) for p in MARKDOWN}
    assert {"README.md", "CONTRIBUTING.md", "docs/design-choices.md", "docs/results.md"} <= names
    assert (ROOT / "docs" / "img" / "dashboard.png").is_file()


def test_readme_stays_short():
    assert len((ROOT / "README.md").read_text(encoding="utf-8").splitlines()) <= 320


@pytest.mark.parametrize("page", MARKDOWN, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_and_anchor_resolves(page):
    problems = [
        f"{page.relative_to(ROOT)}:{number}: {why}"
        for number, target in links(page.read_text(encoding="utf-8"))
        if (why := broken(page, target, page.parent))
    ]
    assert not problems, "\n".join(problems)


def test_every_docs_pointer_in_the_code_resolves():
    problems = []
    for file, line, doc, anchor in code_pointers():
        target = doc + (f"#{anchor}" if anchor else "")
        why = broken(ROOT / file, target, ROOT / "docs")
        if why:
            problems.append(f"{file}:{line}: docs/{why}")
    assert not problems, "\n".join(problems)
