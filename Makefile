# Two commands work on a fresh machine with Python 3.11+ and make: `make run`, `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
SERIAL_TESTS := tests/api/test_fuzz.py tests/web tests/viz/test_browser.py

# The core tests against the declared minimum versions: uv installs every direct
# dependency at the lowest version pyproject.toml allows (--resolution lowest-direct)
# into a scratch venv. A minimum the code has outgrown fails here. The tests are those
# the minimums act on: the numerical core (numpy, scipy, numba, pin, scikit-learn), the
# sources and the virtual participant (scipy.signal, pyxdf, pylsl), storage and export
# (sqlite, pyarrow), settings and protocols (pydantic, pydantic-settings), the typed
# payloads (msgspec) and the channel map from dataset through training to a live block.
# The web layer and the browsers are left to `make test`.
MIN_VENV := .venv-min
MIN_TESTS := tests/features tests/mtu tests/dynamics tests/control tests/intent \
	tests/kernels tests/modelfile tests/training tests/task tests/metrics tests/protocol \
	tests/storage tests/acquisition tests/participants tests/runtime/test_payloads.py \
	tests/runtime/test_channel_map.py tests/runtime/test_muscle_channels.py \
	tests/api/test_settings.py tests/api/test_engine_mode.py

.PHONY: run test test-min lint format bench clean check-js

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

# The browser code's JSDoc types (tsconfig.json; web/static/js stays as it is served):
# TypeScript at package-lock.json's version into node_modules, again when the lock changes.
NODE_STAMP := node_modules/.installed

$(NODE_STAMP): package.json package-lock.json
	npm ci --no-audit --no-fund
	touch $(NODE_STAMP)

check-js: $(NODE_STAMP)
	node_modules/.bin/tsc -p tsconfig.json

run: $(STAMP)
	$(BIN)/impedance-lab serve

test: $(STAMP)
	$(BIN)/ruff check server tests benchmarks
	$(BIN)/ruff format --check server tests benchmarks
	$(BIN)/mypy  # strict over server/runtime, server/api and the engine doubles ([tool.mypy])
	# The browser code's types need npm; a machine with only Python and make skips them
	# (CI has npm: .ci/run).
	@if command -v npm >/dev/null 2>&1; then $(MAKE) --no-print-directory check-js; \
	else echo "check-js skipped: npm is not on the PATH (the browser code's JSDoc types are not checked)"; fi
	# Two workers, a test file each at a time (module fixtures stay in one process).
	# Run on their own afterwards: the schema fuzzing (under xdist schemathesis reports
	# each API operation as one item) and the browser tests (chromium timed out beside
	# a CPU-heavy test in the other worker).
	$(BIN)/pytest -q -ra -n 2 --dist loadfile $(patsubst %,--ignore=%,$(SERIAL_TESTS))
	$(BIN)/pytest -q -ra $(SERIAL_TESTS)

test-min: $(STAMP)
	rm -rf $(MIN_VENV)
	$(BIN)/uv venv --quiet --python $(BIN)/python $(MIN_VENV)
	$(BIN)/uv pip install --quiet --python $(MIN_VENV)/bin/python --resolution lowest-direct -e '.[test]'
	# numba's on-disk cache lives beside the sources: a cache of its own, so the two
	# numba versions do not recompile each other's kernels.
	# Hypothesis keeps its example database apart too: another version's saved examples
	# would be replayed (or dropped) here.
	NUMBA_CACHE_DIR=$(MIN_VENV)/numba-cache HYPOTHESIS_STORAGE_DIRECTORY=$(MIN_VENV)/hypothesis \
		$(MIN_VENV)/bin/python -m pytest -q -ra -n 2 --dist loadfile -p no:cacheprovider \
		$(MIN_TESTS)

lint: $(STAMP)
	$(BIN)/ruff check server tests benchmarks

format: $(STAMP)
	$(BIN)/ruff format server tests benchmarks
	$(BIN)/ruff check --fix server tests benchmarks

bench: $(STAMP)
	$(BIN)/impedance-lab bench all

clean:
	rm -rf $(VENV) $(MIN_VENV) .pytest_cache node_modules
