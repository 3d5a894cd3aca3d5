"""The built distributions work on their own: what `make test-wheel` runs
(after `make wheel`), and CI with it.

    python tests/packaging/check_wheel.py [--sdist] [--python INTERPRETER ...]

The wheel (``dist/*.whl``):

1. carries the package and nothing else: the extension module, the stubs,
   the Python sources and the reference scores, no tests, no agents and no
   Rust sources, within ``MAX_WHEEL_MB``; it is one abi3 wheel for every
   CPython from 3.11;
2. installs into a fresh virtual environment with no Rust toolchain on PATH
   (numpy and gymnasium come from the index, as for a user);
3. runs there, outside the source tree: the README's quickstart, a whole
   episode of the newest id, the native-policy example of
   docs/native-policies.md (on its shipped policy file), and the tests of
   ``WHEEL_TESTS``, which need the package only.

The sdist (``dist/*.tar.gz``) holds what builds the core and nothing else
(``make wheel`` builds the wheel from it, so it is known to build). With
``--sdist`` it also installs into a fresh environment, which builds the
Rust core from it again, and the quickstart runs there. Each ``--python
INTERPRETER`` runs the quickstart and the episode with the same wheel on
another CPython (3.11 or newer), in a fresh environment of its own. It
prints the time and the size of each environment.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
import tomllib
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
from test_docs_snippets import snippets  # noqa: E402  (the pages' snippets, found as that test finds them)

DIST = ROOT / "dist"
#: The wheel's size limit (1.5 MB at 0.2.0, most of it the extension module).
MAX_WHEEL_MB = 4.0
#: What the wheel must hold (under fvvha_gym/).
REQUIRED = ("__init__.py", "_core.pyi", "py.typed", "reference_scores.json", "env.py", "vector.py", "sb3.py", "agents.py")
#: Top-level folders of the repository that must not be in it.
FORBIDDEN = ("tests/", "agents/", "crates/", "docs/", "envs/", "target/")
#: What the sdist must hold to build the core (under fvvha_gym-<version>/),
#: and what it must not: the agents' results, the tests and the docs.
SDIST_REQUIRED = ("pyproject.toml", "Cargo.toml", "Cargo.lock", "crates/plant/Cargo.toml", "crates/pyenv/Cargo.toml", "envs/fvvha_gym/__init__.py", "README.md", "LICENSE")
SDIST_FORBIDDEN = ("agents/", "tests/", "docs/", "target/")
#: Test files that need the installed package only (numpy, gymnasium, pytest,
#: hypothesis), run from a copy outside the source tree, but for their tests
#: marked slow (CI runs those against the source build) or source_tree.
WHEEL_TESTS = (
    "test_api.py",
    "test_autoreset.py",
    "test_bad_input.py",
    "test_cost.py",
    "test_errors.py",
    "test_failure_reward.py",
    "test_panics.py",
    "test_snapshots.py",
    "test_spec.py",
)
#: The tests' helpers, copied with them.
TEST_HELPERS = ("conftest.py",)
NEWEST_EPISODE = """
import gymnasium as gym
import numpy as np
import fvvha_gym

assert fvvha_gym.__file__.startswith({site!r}), fvvha_gym.__file__
env = gym.make(fvvha_gym.DEFAULT_ENV_ID)
obs, info = env.reset(seed=0)
steps, cycles = 0, 0
while True:
    obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape, np.float32))
    steps += 1
    cycles += "cycle" in info
    assert np.all(np.isfinite(obs)) and np.isfinite(reward)
    if terminated or truncated:
        break
assert steps == gym.spec(fvvha_gym.DEFAULT_ENV_ID).max_episode_steps, steps
print(f"{{fvvha_gym.DEFAULT_ENV_ID}}: {{steps}} steps, {{cycles}} cycles, the last spec_met={{info['cycle']['spec_met']}}")
"""


def one(pattern: str) -> Path:
    found = sorted(DIST.glob(pattern))
    if len(found) != 1:
        sys.exit(f"expected one {pattern} in {DIST} (make wheel), found {[p.name for p in found]}")
    return found[0]


def check_contents(wheel: Path) -> None:
    if "-cp311-abi3-" not in wheel.name:
        sys.exit(f"{wheel.name} is not an abi3 wheel for CPython >= 3.11")
    names = zipfile.ZipFile(wheel).namelist()
    missing = [name for name in REQUIRED if f"fvvha_gym/{name}" not in names]
    if not any(name.startswith("fvvha_gym/_core.") and name.endswith((".so", ".pyd")) for name in names):
        missing.append("_core extension module")
    stray = [name for name in names if name.startswith(FORBIDDEN)]
    size_mb = wheel.stat().st_size / 1e6
    print(f"{wheel.name}: {size_mb:.1f} MB, {len(names)} files")
    if missing or stray or size_mb > MAX_WHEEL_MB:
        sys.exit(f"wheel contents: missing {missing}, not allowed {stray[:10]}, {size_mb:.1f} MB (limit {MAX_WHEEL_MB})")


def check_sdist_contents(sdist: Path) -> None:
    with tarfile.open(sdist) as archive:
        names = [name.split("/", 1)[1] for name in archive.getnames() if "/" in name]
    missing = [name for name in SDIST_REQUIRED if name not in names]
    stray = [name for name in names if name.startswith(SDIST_FORBIDDEN)]
    print(f"{sdist.name}: {sdist.stat().st_size / 1e6:.1f} MB, {len(names)} files")
    if missing or stray:
        sys.exit(f"sdist contents: missing {missing}, not allowed {stray[:10]}")


def without_rust() -> dict[str, str]:
    """The environment with no directory on PATH that holds cargo, rustc or
    rustup, and no Rust home: a machine without a Rust toolchain."""
    env = {key: value for key, value in os.environ.items() if key not in ("CARGO_HOME", "RUSTUP_HOME", "VIRTUAL_ENV", "PYTHONPATH")}
    keep = [d for d in env.get("PATH", "").split(os.pathsep) if d and not any((Path(d) / tool).exists() for tool in ("cargo", "rustc", "rustup"))]
    env["PATH"] = os.pathsep.join(keep)
    return env


def fresh_venv(folder: Path, env: dict[str, str], interpreter: str = sys.executable) -> Path:
    subprocess.run([interpreter, "-m", "venv", str(folder)], check=True, env=env)
    return folder / "bin" / "python"


def run(python: Path, code: str, cwd: Path, env: dict[str, str], what: str) -> None:
    done = subprocess.run([str(python), "-c", code], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    if done.returncode != 0:
        sys.exit(f"{what} failed:\n{done.stdout[-2000:]}\n{done.stderr[-3000:]}")
    print(f"{what}: ok  {done.stdout.strip().splitlines()[-1] if done.stdout.strip() else ''}")


def size_mb(folder: Path) -> float:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file()) / 1e6


def snippet(page: str) -> str:
    """The first Python snippet of `page` (a path from the repository root)."""
    return next(code for where, code in snippets() if where.startswith(page + ":"))


def pytest_config(folder: Path) -> None:
    """The repository's pytest settings (pyproject.toml) for the copied tests, without its paths."""
    options = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    lines = ["[pytest]", f"addopts = {options['addopts']}", "markers ="]
    lines += [f"    {marker}" for marker in options["markers"]]
    lines += ["filterwarnings ="] + [f"    {entry}" for entry in options["filterwarnings"]]
    (folder / "pytest.ini").write_text("\n".join(lines) + "\n")


def wheel_venv(wheel: Path, folder: Path, interpreter: str = sys.executable, extras: tuple[str, ...] = ()) -> tuple[Path, str, dict[str, str]]:
    """A fresh virtual environment of `interpreter` in `folder`, with no Rust
    on PATH, holding the wheel (and `extras`): its python, its site-packages
    folder and the environment variables to run it with."""
    env = without_rust()
    python = fresh_venv(folder, env, interpreter)
    if subprocess.run([str(python), "-c", "import shutil, sys; sys.exit(any(shutil.which(t) for t in ('cargo', 'rustc')))"], env=env).returncode:
        sys.exit("a Rust toolchain is still on PATH")
    subprocess.run([str(python), "-m", "pip", "install", "-q", str(wheel), *extras], check=True, env=env)
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], env=env, capture_output=True, text=True, check=True).stdout.strip()
    return python, site, env


def run_as_user(python: Path, site: str, env: dict[str, str], outside: Path, label: str = "") -> None:
    """The README's quickstart and a newest-id episode, run from `outside` (made here)."""
    outside.mkdir()
    run(python, snippet("README.md"), outside, env, f"README quickstart{label}")
    run(python, NEWEST_EPISODE.format(site=site), outside, env, f"newest id, one episode{label}")


def check_wheel(wheel: Path, work: Path) -> None:
    start = time.perf_counter()
    python, site, env = wheel_venv(wheel, work / "venv", extras=("pytest", "hypothesis"))
    print(f"fresh environment with the wheel, numpy, gymnasium, pytest and hypothesis: {time.perf_counter() - start:.0f} s, {size_mb(work / 'venv'):.0f} MB")
    outside = work / "user"
    run_as_user(python, site, env, outside)
    example = snippet("docs/native-policies.md")
    policy = "agents/results/residual/policy.safetensors"
    if policy not in example:
        sys.exit(f"docs/native-policies.md's example no longer loads {policy}: update {Path(__file__).name}")
    (outside / policy).parent.mkdir(parents=True)
    shutil.copy(ROOT / policy, outside / policy)
    run(python, example, outside, env, "native-policy example")
    tests = work / "tests"
    tests.mkdir()
    for name in WHEEL_TESTS + TEST_HELPERS:
        shutil.copy(ROOT / "tests" / name, tests / name)
    pytest_config(tests)
    done = subprocess.run([str(python), "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", "not slow and not source_tree"], cwd=tests, env=env)
    if done.returncode != 0:
        sys.exit(f"the package's own tests failed against the wheel ({len(WHEEL_TESTS)} files)")


def check_other_python(wheel: Path, work: Path, interpreter: str) -> None:
    """The same wheel on another CPython (abi3): the quickstart and a newest-id episode."""
    folder = Path(tempfile.mkdtemp(prefix="venv-", dir=work))
    python, site, env = wheel_venv(wheel, folder / "venv", interpreter)
    version = subprocess.run([str(python), "-c", "import sys; print(sys.version.split()[0])"], env=env, capture_output=True, text=True, check=True).stdout.strip()
    run_as_user(python, site, env, folder / "user", f" (Python {version})")


def check_sdist(sdist: Path, work: Path) -> None:
    start = time.perf_counter()
    env = {key: value for key, value in os.environ.items() if key not in ("VIRTUAL_ENV", "PYTHONPATH")}
    # The repository's build folder: the dependencies' release builds are reused, the two crates build again.
    env["CARGO_TARGET_DIR"] = str(ROOT / "target")
    python = fresh_venv(work / "venv-sdist", env)
    subprocess.run([str(python), "-m", "pip", "install", "-q", str(sdist)], check=True, env=env)
    print(f"fresh environment from the sdist (the Rust core built from it): {time.perf_counter() - start:.0f} s, {size_mb(work / 'venv-sdist'):.0f} MB")
    outside = work / "user-sdist"
    outside.mkdir()
    run(python, snippet("README.md"), outside, env, "README quickstart (sdist)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sdist", action="store_true", help="also install the sdist (a release build of the core)")
    parser.add_argument("--python", action="append", default=[], metavar="INTERPRETER", help="also run the wheel on this CPython (3.11 or newer; repeatable)")
    args = parser.parse_args()
    wheel = one("fvvha_gym-*.whl")
    check_contents(wheel)
    check_sdist_contents(one("fvvha_gym-*.tar.gz"))
    with tempfile.TemporaryDirectory(prefix="fvvha-wheel-") as folder:
        check_wheel(wheel, Path(folder))
        for interpreter in args.python:
            check_other_python(wheel, Path(folder), interpreter)
        if args.sdist:
            check_sdist(one("fvvha_gym-*.tar.gz"), Path(folder))


if __name__ == "__main__":
    main()
