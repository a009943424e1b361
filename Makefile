# The two commands of the README: `make run` (the main job) and `make test` (the test suite).
# Both first run the idempotent set-up (system SUNDIALS, .venv, editable install).
PY := .venv/bin/python

.PHONY: setup run test test-slow bench derive

setup:
	@bash tools/setup.sh

run: setup
	$(PY) -m hmfreduced simulate --N 100 --Kbar 0.8 --F 100 --gamma-mean 0.2 --gamma-std 0.05 --seed 1 --progress

test: setup
	$(PY) -m pytest

test-slow: setup
	$(PY) -m pytest -m slow

bench: setup
	$(PY) bench/bench.py

derive: setup
	$(PY) -m hmfreduced derive
