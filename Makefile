# Entry points; the README's two commands are `make demo` and `make test`.
CARGO ?= cargo
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: setup develop run demo report sweep test test-quick test-rust test-python test-wheel test-sdist wheel docs docs-serve fuzz bench bench-python lint tables

# The main job: a short training of a residual agent on -v2 and the report of
# its measured change against BIF and BIF+ILC on -v2, tracking and seating.
# About 12 min from a fresh clone (8 of them the set-up), 4.5 min after.
DEMO ?= runs/demo
demo:
	@echo "== demo 1/3: set-up (about 8 min from a fresh clone, under a minute once done)"
	@$(MAKE) --no-print-directory develop
	@echo "== demo 2/3: training the -v2 residual configuration for 40 000 steps (about 2 min)"
	rm -rf $(DEMO)
	$(PY) -m agents.train --config residual --timesteps 40000 --eval-freq 20000 --checkpoint-freq 20000 --seed 0 --output $(DEMO)/residual
	@echo "== demo 3/3: learned versus BIF and BIF+ILC on the same -v2 episodes (about 2 min)"
	$(PY) -m agents.evaluate --agent demo-residual=$(DEMO)/residual \
		--controllers bif bif+ilc --sets paper randomized-plants mismatch --episodes 8 --paper-seeds 1 --output $(DEMO)/report
	@echo "== demo done: the report is $(DEMO)/report/report.md"

# Regenerates agents/results/report.{json,md} and its figures from the shipped agents: the -v2
# configurations with all their seeds (agents/results/v2, trained by `make sweep`) and the
# residual-scale run, then the -v1 and the -v0 agents, each in a section of their own on their
# own plant. Each agent acts from its exported policy.safetensors, whole episodes in Rust
# (--native; the torch models give the same tables to within the closed loop's sensitivity to
# an action's last bits). Its measured time on 2 cores: docs/agents-results.md, "Compute".
report: develop
	$(PY) -m agents.evaluate --agent residual=agents/results/v2/residual --agent gains=agents/results/v2/gains \
		--agent residual-ilc=agents/results/v2/residual-ilc --agent residual-scale2=agents/results/v2-scale/residual-scale2 \
		--agent residual-v1=agents/results/v1/residual-v1 --agent gains-v1=agents/results/v1/gains-v1 \
		--agent residual-ilc-v1=agents/results/v1/residual-ilc-v1 \
		--agent residual-v0=agents/results/residual --agent gains-v0=agents/results/gains \
		--agent residual-seating1-v0=agents/results/residual-seating1 --agent residual-scale5-v0=agents/results/residual-scale5 \
		--native --output agents/results

# Trains the shipped -v2 set: 3 configurations x 3 seeds as Ray Tune trials, 2 at a time on
# 2 cores, then the residual at twice the scale (seed 0); the measured time of each run and
# of the whole sweep: docs/agents-results.md, "Compute".
# SWEEP_ARGS=--resume continues an interrupted sweep. The -v1 set (agents/results/v1) came from
# the same command with the *-v1 configurations at 150 000 steps.
SWEEP_ARGS ?=
sweep: develop
	$(PY) -m agents.sweep --configs residual gains residual-ilc --seeds 0 1 2 \
		--cpus-per-trial 1 --output agents/results/v2 $(SWEEP_ARGS)
	$(PY) -m agents.sweep --configs residual-scale2 --seeds 0 \
		--cpus-per-trial 1 --output agents/results/v2-scale $(SWEEP_ARGS)

# The paper's cases (section 5) with BIF, noBIF, PID and BIF+ILC as the -v2 ids run them
# (realistic sensors over 3 noise seeds, the model estimator, the seat logic, the
# noise-matched gains), as a table; `paper_cases` alone gives the -v1 table (ideal sensors).
V2_CASES := --gains noise-matched --sensors default --estimator model --seat-logic on --seeds 3 --oracle envs/fvvha_gym/reference_scores.json
run:
	$(CARGO) run --release -p fvvha-plant --example paper_cases -- $(V2_CASES)

# A virtual environment with the package (built by maturin from crates/pyenv)
# and its extras; pip shows what it downloads and builds. TORCH chooses torch:
# - cpu (the default): PyTorch's CPU-only build from TORCH_INDEX (a download of
#   about 0.2 GB) where that index is reachable; where it is not, pip takes
#   PyPI's default torch, as with cuda;
# - cuda: PyPI's default torch with its CUDA libraries (3 GB): a .venv of about 7.0 GB;
# - skip: no torch and no training extras: the environments (numpy, gymnasium)
#   and maturin only, for users who only need the environments: a .venv of about
#   0.13 GB; the tests and the agents' commands need one of the others.
# README.md, "Two commands", repeats these sizes (tests/test_docs_numbers.py).
TORCH ?= cpu
TORCH_INDEX ?= https://download.pytorch.org/whl/cpu
ifeq ($(TORCH),skip)
EXTRAS :=
SETUP_EXTRA_PACKAGES := "maturin>=1.16,<2"
else ifneq ($(filter $(TORCH),cpu cuda),)
EXTRAS := [train,test,sweep,docs]
SETUP_EXTRA_PACKAGES :=
else
$(error TORCH=$(TORCH): allowed are cpu, cuda and skip)
endif
# `setup` runs once (again when pyproject.toml changes; `rm $(SETUP_STAMP)` forces it);
# after it `develop` keeps the installed package current with the sources. It builds
# the core with the edit loop's profile (python-dev: optimized, no LTO), whose
# artifacts `develop` then reuses; `pip install .` alone builds the release profile.
SETUP_STAMP := $(VENV)/.setup-done
BUILD_STAMP := $(VENV)/.build-current
setup: $(SETUP_STAMP)
$(SETUP_STAMP): pyproject.toml
	@echo "== setup 1/3: virtual environment $(VENV) and a current pip (under a minute)"
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
ifeq ($(TORCH),cpu)
	@echo "== setup 2/3: torch, CPU-only build from $(TORCH_INDEX) (about 1 min; nothing to do if torch is installed)"
	@$(PY) -c "import torch" 2>/dev/null || { test -n "$(TORCH_INDEX)" && $(PY) -m pip install --retries 1 --timeout 20 --index-url $(TORCH_INDEX) torch; } \
		|| echo "== setup 2/3: $(TORCH_INDEX) cannot be reached: step 3 installs PyPI's default torch with its CUDA libraries (about 3 GB more)"
else
	@echo "== setup 2/3: TORCH=$(TORCH): $(if $(filter skip,$(TORCH)),no torch,PyPI's default torch in step 3)"
endif
	@echo "== setup 3/3: fvvha-gym$(EXTRAS) (about 5 min the first time: downloads, then the Rust core's python-dev build; 1-2 min after)"
	MATURIN_PEP517_ARGS="--profile python-dev" $(PY) -m pip install ".$(EXTRAS)" $(SETUP_EXTRA_PACKAGES)
	@touch $(BUILD_STAMP) $@
	@echo "== setup done: $$(du -sh $(VENV) | cut -f1) in $(VENV)"

# The edit loop: after a change to the Rust crates or the package, an
# incremental build (`maturin develop`, profile python-dev: optimized, no LTO)
# installed in editable mode, in a minute or less; nothing when nothing changed.
PACKAGE_SOURCES := $(shell git ls-files crates envs Cargo.toml Cargo.lock pyproject.toml 2>/dev/null)
develop: setup
	@$(MAKE) --no-print-directory $(BUILD_STAMP)
$(BUILD_STAMP): $(PACKAGE_SOURCES)
	VIRTUAL_ENV=$(abspath $(VENV)) $(VENV)/bin/maturin develop --profile python-dev
	@touch $@

# Everything CI checks: the Rust tests (unit, physics, accuracy, paper cases, properties), the
# Python tests, the wheel on its own (no Rust on PATH) and the documentation site.
test: test-rust test-python test-wheel docs

test-rust:
	$(CARGO) test --workspace --locked

# On every core (pytest-xdist), a test file per worker so module fixtures are built once;
# the 25 slowest tests are listed at the end. A worker per core, each on one
# thread (the vector env's pool, torch, BLAS): more threads than cores only
# contend (tests that need a pool of their own pass `num_threads`).
ONE_THREAD := RAYON_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
test-python: develop
	$(ONE_THREAD) $(PY) -m pytest -q -n auto --dist loadfile --durations=25

# For the edit loop, about 1.5 min once built: the Rust unit tests and the Python
# tests not marked slow (CI runs everything: `make test`).
test-quick: develop
	$(CARGO) test --workspace --locked --lib
	$(ONE_THREAD) $(PY) -m pytest -q -n auto --dist loadfile -m "not slow"

# A long run of the fuzz suites that `make test` runs briefly: the Rust
# property suite (proptest over arbitrary bytes; cargo-fuzz would need a nightly
# toolchain) and the Python property tests (hypothesis). It prints what the cases reached.
FUZZ_CASES ?= 100000
FUZZ_EXAMPLES ?= 2000
fuzz: develop
	FVVHA_FUZZ_CASES=$(FUZZ_CASES) $(CARGO) test --release --locked -p fvvha-plant --test fuzz -- --nocapture
	FVVHA_FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) $(PY) -m pytest -q tests/test_fuzz.py

# Criterion benchmark of one closed-loop tick (docs/performance.md).
bench:
	$(CARGO) bench -p fvvha-plant --bench tick

# Steps per second of the Python environments (docs/performance.md).
# Measured on the release build (LTO), as `pip install` gives it to users.
bench-python: setup
	$(PY) -m pip install -q --no-deps --force-reinstall .
	@touch $(BUILD_STAMP)
	$(PY) tests/benchmarks/throughput.py
	$(PY) tests/benchmarks/pickling.py
	PYTHONPATH=. $(PY) tests/benchmarks/evaluation_autoreset.py

# The distributions users install, in dist/: one abi3 wheel (CPython 3.11 and newer) of the
# release build, and the sdist; maturin builds the wheel from the unpacked sdist, so the
# sdist is known to build. `make test-wheel` checks them.
wheel: setup
	rm -rf dist
	VIRTUAL_ENV=$(abspath $(VENV)) $(VENV)/bin/maturin build --release --sdist --out dist
	$(VENV)/bin/twine check --strict dist/*

# The wheel's contents and size, then the wheel in a fresh virtual environment without
# Rust on PATH: the quickstart, a newest-id episode, the native-policy example and the
# tests that need the package only (tests/packaging/check_wheel.py). `make test-sdist`
# also installs the sdist, which builds the core again from source (about 2 min more).
# WHEEL_PYTHONS: more CPython interpreters (3.11 or newer) to run the same wheel on.
WHEEL_PYTHONS ?=
test-wheel: wheel
	$(PY) tests/packaging/check_wheel.py $(foreach python,$(WHEEL_PYTHONS),--python $(python))
test-sdist: wheel
	$(PY) tests/packaging/check_wheel.py --sdist $(foreach python,$(WHEEL_PYTHONS),--python $(python))

# The documentation site, into target/site: docs/ and the API reference from the
# docstrings and _core.pyi (mkdocs-material, mkdocstrings), with the Rust crate's
# reference under rust/; warnings are errors.
docs: setup
	RUSTDOCFLAGS="-D warnings" $(CARGO) doc --workspace --no-deps --locked
	cd docs && NO_MKDOCS_2_WARNING=1 DISABLE_MKDOCS_2_WARNING=true $(abspath $(VENV))/bin/mkdocs build --strict
docs-serve: setup
	cd docs && NO_MKDOCS_2_WARNING=1 DISABLE_MKDOCS_2_WARNING=true $(abspath $(VENV))/bin/mkdocs serve

lint:
	$(CARGO) fmt --all --check
	$(CARGO) clippy --workspace --all-targets --locked -- -D warnings
	RUSTDOCFLAGS="-D warnings" $(CARGO) doc --workspace --no-deps --locked

# Regenerates the tables of docs/controllers.md, docs/performance.md and docs/parameters.md
# (the noise table's figure: agents/noise_figure.py).
tables:
	$(CARGO) run --release -q -p fvvha-plant --example paper_cases
	$(CARGO) run --release -q -p fvvha-plant --example paper_cases -- $(V2_CASES)
	$(CARGO) run --release -q -p fvvha-plant --example noise
	$(CARGO) run --release -q -p fvvha-plant --example mismatch
	$(CARGO) run --release -q -p fvvha-plant --example valves
	$(CARGO) run --release -q -p fvvha-plant --example stability
	$(CARGO) run --release -q -p fvvha-plant --example params_table
	$(CARGO) test -q -p fvvha-plant --test integrator_accuracy -- --nocapture
