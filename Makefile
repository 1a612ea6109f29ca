# Two commands work on a fresh machine with Python 3.11+ and make: `make run`, `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
SERIAL_TESTS := tests/api/test_fuzz.py tests/web/test_browser.py tests/viz/test_browser.py

.PHONY: run test lint format bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/impedance-lab serve

test: $(STAMP)
	$(BIN)/ruff check server tests benchmarks
	$(BIN)/ruff format --check server tests benchmarks
	$(BIN)/mypy  # strict over server/runtime, server/api and the engine doubles ([tool.mypy])
	# Two workers, a test file each at a time (module fixtures stay in one process).
	# Run on their own afterwards: the schema fuzzing (under xdist schemathesis reports
	# each API operation as one item) and the browser tests (chromium timed out beside
	# a CPU-heavy test in the other worker).
	$(BIN)/pytest -q -ra -n 2 --dist loadfile $(patsubst %,--ignore=%,$(SERIAL_TESTS))
	$(BIN)/pytest -q -ra $(SERIAL_TESTS)

lint: $(STAMP)
	$(BIN)/ruff check server tests benchmarks

format: $(STAMP)
	$(BIN)/ruff format server tests benchmarks
	$(BIN)/ruff check --fix server tests benchmarks

bench: $(STAMP)
	$(BIN)/impedance-lab bench all

clean:
	rm -rf $(VENV) .pytest_cache
