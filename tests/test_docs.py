"""README.md, CHANGELOG.md and docs/*.md: their Python examples run and print what they show, and every link
resolves; the changelog's newest entry is the package's version."""

from __future__ import annotations

import doctest
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
CHANGELOG = ROOT / "CHANGELOG.md"
DOCUMENTS = (README, CHANGELOG, *sorted((ROOT / "docs").glob("*.md")))
#: The manual's pages, each linked from the front page.
MANUAL = ("language", "automata", "learning", "verify", "environments", "studies", "formats", "performance",
          "architecture")


def _python_blocks(path: Path) -> list[tuple[int, str]]:
    """Every ```python block of ``path`` with the line it starts on."""
    text = path.read_text(encoding="utf-8")
    return [(text.count("\n", 0, match.start()) + 1, match.group(1))
            for match in re.finditer(r"```python\n(.*?)```", text, flags=re.S)]


PYTHON_BLOCKS = [(path, line, block) for path in DOCUMENTS for line, block in _python_blocks(path)]


def test_the_docs_have_python_examples():
    assert len([b for _, _, b in PYTHON_BLOCKS if ">>>" in b]) >= 3
    assert _python_blocks(README)


@pytest.mark.parametrize(("path", "line", "block"), PYTHON_BLOCKS,
                         ids=[f"{path.relative_to(ROOT)} line {line}" for path, line, _ in PYTHON_BLOCKS])
def test_python_example_holds(path, line, block):
    parser = doctest.DocTestParser()
    runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS)
    name = f"{path.relative_to(ROOT)} line {line}"
    runner.run(parser.get_doctest(block, {}, name, str(path), line))
    assert runner.summarize(verbose=False).failed == 0, name


def test_readme_shows_the_ci_test_command():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert "make test" in ci
    assert "make test" in README.read_text(encoding="utf-8")


def test_the_readme_is_a_front_page_that_links_every_page_of_the_manual():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 250
    assert {f"docs/{page}.md" for page in MANUAL} <= {target.split("#")[0] for target in _links(text)}


def test_the_changelog_starts_with_this_version_and_the_readme_links_it():
    import tlkit

    versions = re.findall(r"^## (\d+\.\d+\.\d+) ", CHANGELOG.read_text(encoding="utf-8"), flags=re.M)
    assert versions[:1] == [tlkit.__version__]
    assert "CHANGELOG.md" in _links(README.read_text(encoding="utf-8"))


# Links ---------------------------------------------------------------------------------------

def _prose(text: str) -> list[str]:
    """The lines of ``text`` outside fenced code blocks, with inline code spans removed."""
    lines, fenced = [], False
    for line in text.splitlines():
        if line.startswith("```"):
            fenced = not fenced
        elif not fenced:
            lines.append(re.sub(r"`[^`]*`", "", line))
    return lines


def _links(text: str) -> list[str]:
    """The targets of Markdown links and images, and of HTML ``src``/``href`` attributes."""
    found = []
    for line in _prose(text):
        found += re.findall(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)", line)
        found += re.findall(r"""\b(?:src|href)=["']([^"']+)["']""", line)
    return found


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading.strip().lower())
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(text: str) -> set[str]:
    """The anchors of every heading of ``text`` (GitHub numbers repeats: ``x``, ``x-1``, ...)."""
    seen: dict[str, int] = {}
    for line in _headings(text):
        base = slug(line)
        count = seen.get(base, 0)
        seen[base] = count + 1
        if count:
            seen[f"{base}-{count}"] = 1
    return set(seen)


def _headings(text: str) -> list[str]:
    lines, fenced = [], False
    for line in text.splitlines():
        if line.startswith("```"):
            fenced = not fenced
        elif not fenced and (match := re.match(r"#{1,6} (.*)", line)):
            lines.append(match.group(1))
    return lines


def broken_links(path: Path) -> list[str]:
    """The relative links and anchors of ``path`` that name no file or no heading."""
    broken = []
    for target in _links(path.read_text(encoding="utf-8")):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):  # https:, mailto:, ...: not checked here
            continue
        file, _, anchor = target.partition("#")
        resolved = (path.parent / file).resolve() if file else path
        if not resolved.exists():
            broken.append(f"{target}: no file {resolved}")
        elif anchor and (resolved.suffix != ".md" or anchor not in anchors(resolved.read_text(encoding="utf-8"))):
            broken.append(f"{target}: no heading #{anchor} in {resolved.name}")
    return broken


@pytest.mark.parametrize("path", DOCUMENTS, ids=[str(path.relative_to(ROOT)) for path in DOCUMENTS])
def test_every_relative_link_resolves(path):
    assert broken_links(path) == []


def test_the_link_check_sees_a_broken_link(tmp_path):
    (tmp_path / "other.md").write_text("# Other page\n\n## The `tlkit` API: one → two\n\n## Again\n\n## Again\n")
    page = tmp_path / "page.md"
    page.write_text("# Page\n\n[ok](other.md#the-tlkit-api-one--two) [ok](other.md#again-1) [ok](#page)\n"
                    "[gone](missing.md) [no heading](other.md#nowhere) ![figure](nothing.svg) [web](https://x.org)\n"
                    "```console\n[not a link](inside-code.md)\n```\n`[not a link](inline.md)`\n")
    assert broken_links(page) == [f"missing.md: no file {tmp_path / 'missing.md'}",
                                  "other.md#nowhere: no heading #nowhere in other.md",
                                  f"nothing.svg: no file {tmp_path / 'nothing.svg'}"]
