# The two commands of the README. Both set up .venv first (idempotent, seconds when done).
.PHONY: setup demo test lint bench

setup:
	@./scripts/setup.sh

demo: setup
	@./scripts/demo.sh

test: setup
	@.venv/bin/python -m pytest -q

lint: setup
	@.venv/bin/ruff check nbvtai cli tests benchmarks

bench: setup
	@for b in benchmarks/*.py; do echo "== $$b"; .venv/bin/python $$b; done
