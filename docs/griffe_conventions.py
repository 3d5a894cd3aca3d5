"""A griffe extension for the API reference (docs/mkdocs.yml). The package's
docstrings follow Sphinx's conventions, which the site reads as Markdown:

- a constant is documented by the ``#:`` comment lines above it; they become
  its docstring;
- a role such as :func:`load` is shown as the code span of its target, and
  "::" before a literal block as ":" (the indented block stays code).
"""

from __future__ import annotations

import ast
import re
from functools import cache
from pathlib import Path
from typing import Any

import griffe

ROLE = re.compile(r":(?:func|class|meth|data|attr|mod|exc|obj|py:\w+):`~?([^`]+)`")
LITERAL_BLOCK = re.compile(r"::$", re.MULTILINE)


@cache
def source_lines(path: Path) -> list[str]:
    return path.read_text().splitlines()


def comment_above(path: Path, lineno: int) -> str | None:
    """The ``#:`` lines right above line `lineno` (1-based) of `path`, without their marker."""
    lines = source_lines(path)
    found: list[str] = []
    index = lineno - 2
    while index >= 0 and lines[index].lstrip().startswith("#:"):
        found.insert(0, lines[index].lstrip()[2:].removeprefix(" "))
        index -= 1
    return "\n".join(found) or None


class SphinxConventions(griffe.Extension):
    def on_attribute_instance(self, *, node: ast.AST | griffe.ObjectNode, attr: griffe.Attribute, **kwargs: Any) -> None:
        if attr.docstring is None and attr.lineno and isinstance(attr.filepath, Path):
            text = comment_above(attr.filepath, attr.lineno)
            if text:
                attr.docstring = griffe.Docstring(text, lineno=attr.lineno, parent=attr)

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        # After loading, so that the docstrings made above are rewritten too.
        for obj in walk(pkg):
            if obj.docstring is not None:
                obj.docstring.value = LITERAL_BLOCK.sub(":", ROLE.sub(r"`\1`", obj.docstring.value))


def walk(obj: griffe.Object) -> list[griffe.Object]:
    found = [obj]
    for member in obj.members.values():
        if not member.is_alias:
            found += walk(member)  # type: ignore[arg-type]
    return found
