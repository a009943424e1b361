# The two commands of the README: `make run` (the main job) and `make test` (lint, the test suite, then the
# documentation built with warnings as errors, so that CI fails on a docstring that does not render).
# Both first run the idempotent set-up (system SUNDIALS, .venv, editable install, then numba's loops
# compiled into its disk cache: ~20 s the first time, ~1 s when current; tools/precompile.py).
PY := .venv/bin/python

.PHONY: setup run test test-slow bench derive docs

setup:
	@bash tools/setup.sh
	@$(PY) tools/precompile.py

run: setup
	$(PY) -m hmfreduced figures

test: setup
	$(PY) -m ruff check .
	$(PY) -m pytest
	$(MAKE) docs

# The site in docs/_build/html: API reference, equations, findings, CLI reference, tutorials. The test suite has
# executed the tutorials into docs/_build/.jupyter_cache, so the build renders them without running them again.
# The API pages are generated afresh (a page of a module since renamed would fail the build).
docs: setup
	rm -rf docs/api/generated
	$(PY) -m sphinx -b html -W --keep-going -q docs docs/_build/html

test-slow: setup
	$(PY) -m pytest -m slow

bench: setup
	$(PY) bench/bench.py

derive: setup
	$(PY) -m hmfreduced derive
