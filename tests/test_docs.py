"""The documentation is self-contained and its links and citations resolve.

(a) No file of the project cites a document outside the repository (the old shared reference
    notes, the design document's text file, absolute paths of somebody's machine).
(b) Every relative Markdown link in README.md and docs/*.md points to an existing file and, with
    an ``#anchor``, to an existing heading of that file.
(c) Every ``docs/<page>.md`` cited from code, tests or docs exists, and so does a cited
    ``#anchor`` or ``§Heading``.

Anchors follow GitHub's rule (docs/README.md#citing-a-section-from-code): the heading text in
lower case, punctuation dropped, spaces replaced by ``-``, ``-1``, ``-2``... for repeats.

The forbidden strings are assembled from pieces so that this file does not cite them itself.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

#: what (a) and (c) scan: these directories (recursively) and these top-level files
SCAN_DIRS = ("dentical", "tests", "docs", "bench", "scripts", "data")
SCAN_FILES = ("README.md", "Makefile", "pyproject.toml")
SKIP_DIRS = {"__pycache__", ".pytest_cache", ".hypothesis", ".ruff_cache", ".mypy_cache"}
MAX_BYTES = 4_000_000

# --- forbidden citations, built from pieces ---------------------------------------------------

_REF = "REFER" + "ENCE"
_SHARED = ".." + "/" + "shared"
_THESIS_FILE = "thesis" + "-draft" + ".txt"
_ABS_DIRS = ("wo" + "rk", "ho" + "me", "ro" + "ot")

FORBIDDEN: tuple[tuple[str, re.Pattern[str]], ...] = (
    ("the shared reference notes", re.compile(r"\b" + _REF + r"\b")),
    ("the shared reference notes", re.compile(r"\b" + _REF + r"\.md\b", re.IGNORECASE)),
    ("a path outside the repository", re.compile(re.escape(_SHARED))),
    ("the design document's text file", re.compile(re.escape(_THESIS_FILE), re.IGNORECASE)),
    (
        "an absolute path",
        re.compile(r"(?<![\w.:/~-])/(?:" + "|".join(_ABS_DIRS) + r")/"),
    ),
)


def project_files(root: Path = ROOT) -> Iterator[Path]:
    """The text files (a) and (c) scan, in a stable order."""
    for name in SCAN_FILES:
        if (root / name).is_file():
            yield root / name
    for d in SCAN_DIRS:
        base = root / d
        if not base.is_dir():
            continue
        for p in sorted(base.rglob("*")):
            rel = p.relative_to(root).parts
            if any(part in SKIP_DIRS or part.startswith(".") for part in rel):
                continue
            if p.is_file() and p.stat().st_size <= MAX_BYTES and p.suffix not in {".pyc", ".png"}:
                yield p


def read_text(path: Path) -> str | None:
    """The file as text, or None for a binary file."""
    data = path.read_bytes()
    if b"\0" in data:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def forbidden_citations(path: Path, root: Path = ROOT) -> list[str]:
    """'file:line: what' for every forbidden citation in one file."""
    text = read_text(path)
    if text is None:
        return []
    out = []
    for lineno, line in enumerate(text.splitlines(), 1):
        for what, pattern in FORBIDDEN:
            m = pattern.search(line)
            if m:
                out.append(f"{path.relative_to(root)}:{lineno}: cites {what} ({m.group(0)!r})")
                break  # one report per line
    return out


# --- Markdown: headings, anchors, links -------------------------------------------------------

_FENCE = re.compile(r"^\s*(```|~~~)")
_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
_INLINE_CODE = re.compile(r"(`+)(.+?)\1")
_LINK = re.compile(r"!?\[((?:[^\[\]]|\[[^\]]*\])*)\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_HTML_ANCHOR = re.compile(r"<a\s+(?:name|id)=\"([^\"]+)\"", re.IGNORECASE)
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")


def prose_lines(text: str) -> Iterator[tuple[int, str]]:
    """(line number, line) outside fenced code blocks."""
    fence = None
    for lineno, line in enumerate(text.splitlines(), 1):
        m = _FENCE.match(line)
        if m:
            if fence is None:
                fence = m.group(1)
            elif m.group(1) == fence:
                fence = None
            continue
        if fence is None:
            yield lineno, line


def github_anchor(heading: str) -> str:
    """GitHub's anchor for a heading text (before de-duplication)."""
    text = _INLINE_CODE.sub(lambda m: m.group(2), heading)
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", text)  # a link keeps its text
    text = re.sub(r"<[^>]+>", "", text)  # inline HTML
    text = text.strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)  # drop punctuation (Unicode letters stay)
    return text.replace(" ", "-")


def anchors(text: str) -> set[str]:
    """Every anchor a Markdown text defines, with GitHub's -1, -2 suffixes for repeats."""
    seen: dict[str, int] = {}
    out: set[str] = set()
    for _, line in prose_lines(text):
        out.update(_HTML_ANCHOR.findall(line))
        m = _HEADING.match(line)
        if not m:
            continue
        base = github_anchor(m.group(2))
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out


_anchor_cache: dict[Path, set[str]] = {}


def anchors_of(path: Path) -> set[str]:
    path = path.resolve()
    if path not in _anchor_cache:
        _anchor_cache[path] = anchors(path.read_text(encoding="utf-8"))
    return _anchor_cache[path]


def links(text: str) -> Iterator[tuple[int, str]]:
    """(line number, target) of every Markdown link or image outside code."""
    for lineno, line in prose_lines(text):
        line = _INLINE_CODE.sub("", line)
        for m in _LINK.finditer(line):
            yield lineno, m.group(2)


def broken_links(md: Path, root: Path = ROOT) -> list[str]:
    """'file:line: problem' for every relative link of one Markdown file that does not resolve."""
    text = md.read_text(encoding="utf-8")
    out = []
    where = md.relative_to(root)
    for lineno, target in links(text):
        if _SCHEME.match(target):  # http:, https:, mailto:
            continue
        path_part, _, anchor = target.partition("#")
        dest = (md.parent / path_part).resolve() if path_part else md.resolve()
        try:
            dest.relative_to(root.resolve())
        except ValueError:
            out.append(f"{where}:{lineno}: link {target!r} leaves the repository")
            continue
        if not dest.exists():
            out.append(f"{where}:{lineno}: link {target!r}: no such file")
            continue
        if anchor:
            if dest.suffix != ".md" or dest.is_dir():
                out.append(f"{where}:{lineno}: link {target!r}: anchor on a non-Markdown target")
            elif anchor not in anchors_of(dest):
                page = path_part or md.name
                out.append(f"{where}:{lineno}: link {target!r}: no heading #{anchor} in {page}")
    return out


# --- citations of docs/<page>.md from anywhere ------------------------------------------------

_CITE = re.compile(r"(?<![\w-])docs/([a-z_]+\.md)(?:#([\w-]+)|\s*§\s*([^\s,;:()\[\]`'\"]+))?")


def _section_matches(word: str, page_anchors: Iterable[str]) -> bool:
    w = github_anchor(word.rstrip("."))
    if not w:
        return False
    pattern = re.compile(r"(?:^|-)" + re.escape(w) + r"(?:$|-)")
    return any(pattern.search(a) for a in page_anchors)


def broken_citations(path: Path, root: Path = ROOT, docs: Path | None = None) -> list[str]:
    """'file:line: problem' for every cited docs page, anchor or § section that does not exist."""
    docs = docs if docs is not None else root / "docs"
    text = read_text(path)
    if text is None:
        return []
    out = []
    where = path.relative_to(root)
    for lineno, line in enumerate(text.splitlines(), 1):
        for m in _CITE.finditer(line):
            page, anchor, section = m.group(1), m.group(2), m.group(3)
            dest = docs / page
            if not dest.is_file():
                out.append(f"{where}:{lineno}: cites docs/{page}, which does not exist")
                continue
            if anchor and anchor not in anchors_of(dest):
                out.append(f"{where}:{lineno}: cites docs/{page}#{anchor}: no such heading")
            if section:
                if section[0].isdigit():
                    out.append(
                        f"{where}:{lineno}: cites docs/{page} §{section}: the pages have no "
                        "numbered sections; cite a #anchor"
                    )
                elif not _section_matches(section, anchors_of(dest)):
                    out.append(f"{where}:{lineno}: cites docs/{page} §{section}: no such heading")
    return out


def _markdown_pages(root: Path = ROOT) -> list[Path]:
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


# --- the checks -------------------------------------------------------------------------------


def test_no_citation_outside_the_repository():
    problems = [p for f in project_files() for p in forbidden_citations(f)]
    assert not problems, "\n".join(problems)


def test_markdown_links_resolve():
    problems = [p for md in _markdown_pages() for p in broken_links(md)]
    assert not problems, "\n".join(problems)


def test_cited_docs_sections_exist():
    problems = [p for f in project_files() for p in broken_citations(f)]
    assert not problems, "\n".join(problems)


def test_docs_index_lists_every_page():
    index = (DOCS / "README.md").read_text(encoding="utf-8")
    listed = {t for _, t in links(index)}
    missing = [p.name for p in sorted(DOCS.glob("*.md")) if p.name != "README.md" and p.name not in listed]
    assert not missing, f"docs/README.md does not link {missing}"


def test_scan_covers_the_project():
    """The scan sees code, tests and docs (guards against a silently empty file list)."""
    seen = {f.relative_to(ROOT).as_posix() for f in project_files()}
    for must in ("README.md", "dentical/kinematics/robot.py", "tests/test_docs.py", "docs/kinematics.md"):
        assert must in seen


# --- the checkers themselves can fail ---------------------------------------------------------


@pytest.mark.parametrize(
    "heading, anchor",
    [
        ("Euler angles", "euler-angles"),
        (
            "At run time: compensate, then move to the tool tip",
            "at-run-time-compensate-then-move-to-the-tool-tip",
        ),
        ("Identifiability, and the refusals", "identifiability-and-the-refusals"),
        (
            "The numeric cross-check (`dentical kinematics check`)",
            "the-numeric-cross-check-dentical-kinematics-check",
        ),
        ("Robot model files (`--robot-model FILE`)", "robot-model-files---robot-model-file"),
        ("Choice of γ", "choice-of-γ"),
        ("Spindle drive: CiA 402 over CANopen", "spindle-drive-cia-402-over-canopen"),
    ],
)
def test_github_anchor(heading, anchor):
    assert github_anchor(heading) == anchor


def test_repeated_headings_get_suffixes():
    text = "# A\n## Refusals\n```\n# not a heading\n```\n## Refusals\n### Refusals\n"
    assert anchors(text) == {"a", "refusals", "refusals-1", "refusals-2"}


def _tree(tmp_path: Path) -> Path:
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "page.md").write_text("# Page\n\n## Good heading\n\ntext\n", encoding="utf-8")
    return tmp_path


def test_broken_links_are_caught(tmp_path):
    root = _tree(tmp_path)
    md = root / "docs" / "index.md"
    md.write_text(
        "[ok](page.md) [ok](page.md#good-heading) [ok](#here) [web](https://example.org/x)\n"
        "# Here\n"
        "[bad](missing.md)\n"
        "[bad](page.md#no-such-heading)\n"
        "[out](../../elsewhere.md)\n"
        "`[ignored](in-code.md)`\n"
        "```\n[ignored](in-fence.md)\n```\n",
        encoding="utf-8",
    )
    problems = broken_links(md, root)
    assert len(problems) == 3, problems
    assert "index.md:3" in problems[0] and "no such file" in problems[0]
    assert "index.md:4" in problems[1] and "#no-such-heading" in problems[1]
    assert "leaves the repository" in problems[2]


def test_broken_citations_are_caught(tmp_path):
    root = _tree(tmp_path)
    src = root / "mod.py"
    d = "do" + "cs/"  # so that this file does not cite pages of its own tree
    src.write_text(
        f'"""See {d}page.md, {d}page.md#good-heading and {d}page.md §Good."""\n'
        f"# {d}nothere.md\n"
        f"# {d}page.md#bad-anchor\n"
        f"# {d}page.md §7\n"
        f"# {d}page.md §Missing\n",
        encoding="utf-8",
    )
    problems = broken_citations(src, root)
    assert [p.split(":")[1] for p in problems] == ["2", "3", "4", "5"], problems


def test_forbidden_citations_are_caught(tmp_path):
    src = tmp_path / "mod.py"
    src.write_text(
        "# fine: see docs/conventions.md and https://example.org/home/page\n"
        f"# bad: {_REF}.md §3\n"
        f"# bad: {_SHARED}/notes\n"
        f"# bad: {_THESIS_FILE}\n"
        f"# bad: /{_ABS_DIRS[0]}/main/x.py\n"
        f"# bad: /{_ABS_DIRS[1]}/me/x.py\n",
        encoding="utf-8",
    )
    problems = forbidden_citations(src, tmp_path)
    assert sorted({int(p.split(":")[1]) for p in problems}) == [2, 3, 4, 5, 6], problems
