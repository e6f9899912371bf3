# The two commands of the README. Both set up .venv first (idempotent, seconds when done).
.PHONY: setup demo record test lint bench

setup:
	@./scripts/setup.sh

# Writes its reports to out/demo/ (never a tracked file) and compares its tables with the record's in results/.
demo: setup
	@./scripts/demo.sh

# The one command that rewrites the record: the same run, its reports written into results/ and results/objects/.
record: setup
	@./scripts/demo.sh --record

# Worker processes: most of the suite's time is single-threaded kernel compilation (Taichi compiles each kernel
# for each simulator object it is bound to), so a second process nearly halves it on two cores; a third costs
# nothing more there and keeps each worker far from Taichi's 512 SNode trees per process (docs/guide/install.md).
test: setup
	@.venv/bin/python -m pytest -q -n 3 --dist worksteal --durations=15

lint: setup
	@.venv/bin/ruff check nbvtai cli tests benchmarks

bench: setup
	@for b in benchmarks/*.py; do echo "== $$b"; .venv/bin/python $$b; done
