"""The package version has one source, the workspace's ``Cargo.toml``: the
installed distribution and ``fvvha_gym.__version__`` both carry it."""

import importlib.metadata
import re
import tomllib
from pathlib import Path

import fvvha_gym

ROOT = Path(__file__).resolve().parents[1]


def test_the_version_is_the_workspace_version_everywhere() -> None:
    workspace = tomllib.loads((ROOT / "Cargo.toml").read_text())["workspace"]["package"]["version"]
    assert fvvha_gym.__version__ == workspace
    assert importlib.metadata.version("fvvha-gym") == workspace
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert "version" not in pyproject and "version" in pyproject["dynamic"]
    citation = re.search(r"^version: (\S+)$", (ROOT / "CITATION.cff").read_text(), re.MULTILINE)
    assert citation is not None and citation.group(1) == workspace
