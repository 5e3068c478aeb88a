# The commands of the README and CONTRIBUTING.md. Each installs what it needs first (scripts/setup.sh).
.PHONY: setup demo test bench lint format check deadcode
setup:
	@bash scripts/setup.sh
	@.venv/bin/roughsense warmup --quiet

demo: setup
	.venv/bin/roughsense demo -o roughsense-demo

test: setup
	.venv/bin/python -m pytest

bench: setup
	.venv/bin/python benchmarks/run.py

lint: setup
	.venv/bin/ruff check .

# rewrite the code the way `make check` wants it (lint fixes, then formatting)
format: setup
	.venv/bin/ruff check --fix .
	.venv/bin/ruff format .

# the static checks of CI: lint, formatting, types (core/ and io/), the import contract
check: setup
	.venv/bin/ruff check .
	.venv/bin/ruff format --check .
	.venv/bin/python -m mypy
	.venv/bin/python -m pytest -q -p no:cacheprovider tests/test_architecture.py

# candidates for dead code (check each by hand: numba kernels and CLI hooks are called indirectly)
deadcode: setup
	.venv/bin/vulture roughsense --min-confidence 60

# coverage-guided fuzzing of the readers (atheris; not part of `make test`): FUZZ_SECONDS per
# target, FUZZ_TARGETS a subset (fuzz/targets.py); corpora and crash inputs in fuzz/out/
FUZZ_SECONDS ?= 60
FUZZ_TARGETS ?=
.PHONY: fuzz
fuzz: setup
	@.venv/bin/python -m pip install -q "atheris>=2.3" 2>/dev/null || echo "atheris did not install: the property tests with more examples instead"
	.venv/bin/python fuzz/run.py --seconds $(FUZZ_SECONDS) $(FUZZ_TARGETS)

# the red-team audit of the command line (issue 14, docs/REDTEAM.md): every hostile case of the
# issue and more, against the CLI in subprocesses; a table of case -> result (minutes; not in `make test`)
.PHONY: redteam
redteam: setup
	.venv/bin/python fuzz/redteam.py
