"""Every Python snippet of the README and of docs/ runs, each in a fresh
interpreter from the repository root, as a reader would paste it.

A snippet whose first line is ``# skip-test: <reason>`` (a training run of
minutes, say) is reported as skipped with that reason; the README's
quickstart carries no such line.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```python\n(.*?)^```", re.MULTILINE | re.DOTALL)
SKIP = re.compile(r"#\s*skip-test:\s*(.+)")
#: Part of the DeprecationWarning of an old argument name.
RENAMED_WARNING = "the old name will be removed in the next release"


def snippets() -> list[tuple[str, str]]:
    found = []
    for page in PAGES:
        text = page.read_text()
        for match in FENCE.finditer(text):
            line = text.count("\n", 0, match.start()) + 1
            found.append((f"{page.relative_to(ROOT)}:{line}", match.group(1)))
    return found


SNIPPETS = snippets()


def test_the_readme_has_a_quickstart_that_is_run() -> None:
    readme = [code for where, code in SNIPPETS if where.startswith("README.md")]
    assert readme and not SKIP.match(readme[0].splitlines()[0])


def test_the_readme_stays_a_short_front_door() -> None:
    # Details belong on the docs/ pages; the README links to them.
    assert len((ROOT / "README.md").read_text().splitlines()) <= 150


@pytest.mark.parametrize(("where", "code"), SNIPPETS, ids=[where for where, _ in SNIPPETS])
def test_snippet_runs(where: str, code: str) -> None:
    skip = SKIP.match(code.splitlines()[0])
    if skip:
        pytest.skip(skip.group(1))
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"{where} failed:\n{done.stderr[-3000:]}"
    # A renamed argument's warning points at the snippet's line (here __main__, shown by default).
    assert RENAMED_WARNING not in done.stderr, f"{where} uses an old argument name:\n{done.stderr[-3000:]}"


LINK = re.compile(r"\]\(([^)\s]+)\)")


def anchors(page: Path) -> set[str]:
    """The heading anchors a git host generates for `page`: lower case,
    punctuation dropped, spaces to hyphens."""
    headings = re.findall(r"^#+\s+(.+)$", page.read_text(), re.MULTILINE)
    return {re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-") for heading in headings}


@pytest.mark.parametrize("page", PAGES, ids=[str(page.relative_to(ROOT)) for page in PAGES])
def test_every_relative_link_leads_to_a_file_and_heading_of_the_repository(page: Path) -> None:
    broken = []
    for target in LINK.findall(page.read_text()):
        if re.match(r"https?://", target):
            continue
        path, _, anchor = target.partition("#")
        linked = (page.parent / path).resolve() if path else page
        if not linked.exists() or (anchor and anchor not in anchors(linked)):
            broken.append(target)
    assert broken == []
