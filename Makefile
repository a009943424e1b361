# The two commands of the README: `make run` (the main job) and `make test` (lint, then the test suite).
# Both first run the idempotent set-up (system SUNDIALS, .venv, editable install, then numba's loops
# compiled into its disk cache: ~20 s the first time, ~1 s when current; tools/precompile.py).
PY := .venv/bin/python

.PHONY: setup run test test-slow bench derive

setup:
	@bash tools/setup.sh
	@$(PY) tools/precompile.py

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
