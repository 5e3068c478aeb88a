# The two commands of the README. Each installs what it needs first (scripts/setup.sh).
.PHONY: setup demo test bench lint
setup:
	@bash scripts/setup.sh

demo: setup
	.venv/bin/roughsense demo -o roughsense-demo

test: setup
	.venv/bin/python -m pytest

bench: setup
	.venv/bin/python benchmarks/run.py

lint: setup
	.venv/bin/ruff check .
