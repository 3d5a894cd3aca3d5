# Entry points; the README's two commands are `make run` and `make test`.
CARGO ?= cargo

.PHONY: run test bench lint tables

# The paper's cases (section 5) with BIF, noBIF and PID, as a table.
run:
	$(CARGO) run --release -p fvvha-plant --example paper_cases

# Everything CI checks: unit, physics, accuracy, paper-case and property tests.
test:
	$(CARGO) test --workspace --locked

# Criterion benchmark of one closed-loop tick (README, Performance).
bench:
	$(CARGO) bench -p fvvha-plant --bench tick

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
