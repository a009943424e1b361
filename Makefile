# The two commands of the README: `make run` (the main job) and `make test` (lint, then the test suite).
# Both first run the idempotent set-up (system SUNDIALS, .venv, editable install).
PY := .venv/bin/python

.PHONY: setup run test test-slow bench derive

setup:
	@bash tools/setup.sh

run: setup
	$(PY) -m hmfreduced figures

test: setup
	$(PY) -m ruff check .
	$(PY) -m pytest

test-slow: setup
	$(PY) -m pytest -m slow

bench: setup
	$(PY) bench/bench.py

derive: setup
	$(PY) -m hmfreduced derive
