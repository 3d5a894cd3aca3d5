"""The API reference of the documentation site (docs/reference/, built by
`make docs`) covers the package: every public name of ``fvvha_gym`` has an
entry, and the entry has a text, read as the site reads it (griffe, with the
site's extension for the package's conventions)."""

from __future__ import annotations

import re
from pathlib import Path

import griffe
import pytest

import fvvha_gym

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT / "docs" / "reference"
ENTRY = re.compile(r"^::: ([\w.]+)$", re.MULTILINE)


def entries() -> set[str]:
    return {name for page in REFERENCE.glob("*.md") for name in ENTRY.findall(page.read_text())}


@pytest.fixture(scope="module")
def package() -> griffe.Module:
    extensions = griffe.load_extensions(str(ROOT / "docs" / "griffe_conventions.py"))
    loaded = griffe.load("fvvha_gym", search_paths=[str(ROOT / "envs")], extensions=extensions, allow_inspection=False)
    assert isinstance(loaded, griffe.Module)
    return loaded


def test_every_public_name_has_a_reference_entry() -> None:
    missing = sorted(set(fvvha_gym.__all__) - {name.removeprefix("fvvha_gym.") for name in entries()})
    assert missing == []


def test_the_loader_and_the_sb3_adapter_have_entries() -> None:
    assert {"fvvha_gym.agents", "fvvha_gym.sb3"} <= entries()


@pytest.mark.parametrize("name", sorted(fvvha_gym.__all__))
def test_every_public_name_has_a_text(package: griffe.Module, name: str) -> None:
    obj = package[name]
    docstring = obj.docstring
    assert docstring is not None and docstring.value.strip(), f"fvvha_gym.{name} has no docstring (nor #: comment) for the reference"
    # Sphinx roles would show as raw text on the site: the extension rewrites them.
    assert ":class:`" not in docstring.value and ":func:`" not in docstring.value


def test_every_entry_names_an_object_that_exists(package: griffe.Module) -> None:
    unknown = []
    for name in sorted(entries()):
        try:
            package[name.removeprefix("fvvha_gym.")] if name != "fvvha_gym" else package
        except KeyError:
            unknown.append(name)
    assert unknown == []
