# Entry points; the README's commands are `make setup`, `make run` and `make test`.
CARGO ?= cargo
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: setup run test test-rust test-python bench bench-python lint tables

# The paper's cases (section 5) with BIF, noBIF and PID, as a table.
run:
	$(CARGO) run --release -p fvvha-plant --example paper_cases

# A virtual environment with the package (built by maturin from crates/pyenv) and its test and training extras.
setup:
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet ".[train,test]"

# Everything CI checks: the Rust tests (unit, physics, accuracy, paper cases, properties) and the Python tests.
test: test-rust test-python

test-rust:
	$(CARGO) test --workspace --locked

test-python: setup
	$(PY) -m pytest -q

# Criterion benchmark of one closed-loop tick (README, Performance).
bench:
	$(CARGO) bench -p fvvha-plant --bench tick

# Steps per second of the Python environments (README, Performance).
bench-python: setup
	$(PY) tests/benchmarks/throughput.py

lint:
	$(CARGO) fmt --all --check
	$(CARGO) clippy --workspace --all-targets --locked -- -D warnings
	RUSTDOCFLAGS="-D warnings" $(CARGO) doc --workspace --no-deps --locked

# Regenerates the tables the README shows.
tables:
	$(CARGO) run --release -q -p fvvha-plant --example paper_cases
	$(CARGO) run --release -q -p fvvha-plant --example mismatch
	$(CARGO) run --release -q -p fvvha-plant --example valve_lag
	$(CARGO) run --release -q -p fvvha-plant --example params_table
	$(CARGO) test -q -p fvvha-plant --test integrator_accuracy -- --nocapture
