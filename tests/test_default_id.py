"""One default environment id: ``fvvha_gym.DEFAULT_ENV_ID``, of the newest
registered version, and every default or example id of that version.

Scanned are the package (``envs/fvvha_gym/``) and ``agents/``, with ``ast``:
function and class-field defaults, ``default=`` arguments (argparse),
constants named ``*DEFAULT*``, and in docstrings the examples
``make("...")``, ``make_vec("...")``, ``make_vec_env("...")`` and
``--env ...``; and the same examples in the fenced code blocks (the
quickstarts) of the README and of ``docs/``. An id named in prose or a table
(the commands the older agents were trained with, a measurement on ``-v1``),
in code or in a configuration of ``agents/configs.yml`` names its version on
purpose and is not a default.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym

import fvvha_gym

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "envs" / "fvvha_gym"
SOURCES = sorted([*PACKAGE.glob("*.py"), *PACKAGE.glob("*.pyi"), *(ROOT / "agents").rglob("*.py")])
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
#: Where the one default id is defined.
DEFINITION = PACKAGE / "__init__.py"
ID = r"fvvha_gym/\w+-v\d+"
EXAMPLE = re.compile(rf"""\bmake(?:_vec)?(?:_env)?\(\s*["']({ID})["']|--env[ =]({ID})\b""")
FENCE = re.compile(r"^```[\w-]*\n(.*?)^```", re.MULTILINE | re.DOTALL)


@dataclass(frozen=True)
class Found:
    """A default or example id: where (file:line), what kind, the id."""

    where: str
    kind: str
    env_id: str


def version(env_id: str) -> int:
    match = re.search(r"-v(\d+)$", env_id)
    assert match, env_id
    return int(match.group(1))


def _id_constant(node: ast.AST | None) -> str | None:
    if isinstance(node, ast.Constant) and isinstance(node.value, str) and re.fullmatch(ID, node.value):
        return node.value
    return None


def _examples(text: str, where: str, first_line: int, kind: str) -> list[Found]:
    return [
        Found(f"{where}:{first_line + text.count(chr(10), 0, m.start())}", kind, m.group(1) or m.group(2))
        for m in EXAMPLE.finditer(text)
    ]


def python_ids(source: str, where: str) -> list[Found]:
    """The default and docstring-example ids of a Python source, by line."""
    found: list[Found] = []

    def note(node: ast.AST | None, kind: str) -> None:
        env_id = _id_constant(node)
        if env_id is not None:
            found.append(Found(f"{where}:{getattr(node, 'lineno')}", kind, env_id))

    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            for default in (*node.args.defaults, *node.args.kw_defaults):
                note(default, "function default")
        elif isinstance(node, ast.Call):
            for keyword in node.keywords:
                if keyword.arg == "default":
                    note(keyword.value, "default=")
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(isinstance(t, ast.Name) and "DEFAULT" in t.id.upper() for t in targets):
                note(node.value, "constant")
        if isinstance(node, ast.ClassDef):
            for statement in node.body:
                if isinstance(statement, ast.AnnAssign):
                    note(statement.value, "field default")
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            docstring = ast.get_docstring(node, clean=False)
            if docstring is not None:
                found += _examples(docstring, where, node.body[0].lineno, "docstring example")
    return sorted(set(found), key=lambda f: (int(f.where.rpartition(":")[2]), f.kind, f.env_id))


def markdown_ids(text: str, where: str) -> list[Found]:
    """The example ids of a Markdown page's fenced code blocks."""
    found: list[Found] = []
    for fence in FENCE.finditer(text):
        found += _examples(fence.group(1), where, text.count("\n", 0, fence.start(1)) + 1, "page example")
    return found


def repository_ids() -> list[Found]:
    found: list[Found] = []
    for path in SOURCES:
        found += python_ids(path.read_text(), str(path.relative_to(ROOT)))
    for page in PAGES:
        found += markdown_ids(page.read_text(), str(page.relative_to(ROOT)))
    return found


def test_the_default_id_is_registered_and_of_the_newest_version() -> None:
    assert fvvha_gym.DEFAULT_ENV_ID in gym.registry
    newest = max(version(env_id) for env_id in gym.registry if env_id.startswith("fvvha_gym/"))
    assert version(fvvha_gym.DEFAULT_ENV_ID) == newest


def test_every_default_and_example_id_is_of_the_default_version() -> None:
    found = repository_ids()
    # The scan reaches the examples it is about: the README's quickstart at least.
    assert any(f.where.startswith("README.md:") for f in found)
    expected = version(fvvha_gym.DEFAULT_ENV_ID)
    assert [f for f in found if version(f.env_id) != expected] == []


def test_the_default_id_is_defined_once() -> None:
    # Elsewhere a default is the constant itself, imported from fvvha_gym.
    constants = [f for f in repository_ids() if f.kind == "constant"]
    assert {f.where.rpartition(":")[0] for f in constants} <= {str(DEFINITION.relative_to(ROOT))}


def test_the_scan_finds_every_kind_of_default_and_nothing_else() -> None:
    source = '''"""A module.

    env = gym.make("fvvha_gym/ValveLift-v0")
    python -m agents.train --env fvvha_gym/ValveLiftRandomized-v1 --seed 0
"""
import argparse
from dataclasses import dataclass

DEFAULT_ENV = "fvvha_gym/ValveLift-v0"
PINNED = "fvvha_gym/ValveLift-v1"


def make_vec_env(env_id: str = "fvvha_gym/ValveLift-v1", *, other: str = "fvvha_gym/ValveLiftGains-v0") -> None:
    """A batch. ::

        venv = make_vec_env("fvvha_gym/ValveLift-v1", n_envs=8)
        agent = load("agents/results/gains")
    """
    gym.make("fvvha_gym/ValveLift-v0")


@dataclass
class Settings:
    env: str = "fvvha_gym/ValveLift-v0"


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser()
    p.add_argument("--env", default="fvvha_gym/ValveLift-v1", help="not fvvha_gym/ValveLift-v0")
    return p
'''
    found = [(f.where, f.kind, f.env_id) for f in python_ids(source, "m.py")]
    assert found == [
        ("m.py:3", "docstring example", "fvvha_gym/ValveLift-v0"),
        ("m.py:4", "docstring example", "fvvha_gym/ValveLiftRandomized-v1"),
        ("m.py:9", "constant", "fvvha_gym/ValveLift-v0"),
        ("m.py:13", "function default", "fvvha_gym/ValveLift-v1"),
        ("m.py:13", "function default", "fvvha_gym/ValveLiftGains-v0"),
        ("m.py:16", "docstring example", "fvvha_gym/ValveLift-v1"),
        ("m.py:24", "field default", "fvvha_gym/ValveLift-v0"),
        ("m.py:29", "default=", "fvvha_gym/ValveLift-v1"),
    ]
    page = """Prose names `fvvha_gym/ValveLift-v1` and `gym.make("fvvha_gym/ValveLift-v1")` on purpose.

| agent | `--env fvvha_gym/ValveLiftRandomized-v0` |

```python
env = gym.make("fvvha_gym/ValveLift-v0")
```

```sh
python -m agents.train --algo sac --env fvvha_gym/ValveLiftRandomized-v1 --output runs/x
```
"""
    assert [(f.where, f.env_id) for f in markdown_ids(page, "p.md")] == [
        ("p.md:6", "fvvha_gym/ValveLift-v0"),
        ("p.md:10", "fvvha_gym/ValveLiftRandomized-v1"),
    ]
    # Of the default version, nothing is reported.
    expected = f"-v{version(fvvha_gym.DEFAULT_ENV_ID)}"
    current = re.sub(r"-v\d+\b", expected, source)
    assert {version(f.env_id) for f in python_ids(current, "m.py")} == {version(fvvha_gym.DEFAULT_ENV_ID)}
