# Two commands on a fresh machine:   make table   (main job: the quick comparison table)   and   make test   (tests).
# Each creates .venv and installs everything it needs from nothing.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: install table demo test lint test-slow bench browser clean

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	# The CPU wheel of torch lies on disk; a bare `torch` requirement would pull a CUDA build.
	$(BIN)/pip install torch==2.13.0
	$(BIN)/pip install -e '.[test]'
	touch $(STAMP)

table: $(STAMP)
	$(BIN)/python -m studies table1 --quick --out results/table1 --resume

demo: $(STAMP)
	$(BIN)/python -m studies demo --out results/demo

# lint and format (ruff), the layer contracts (import-linter; both configured in pyproject.toml), then the tests
test: lint
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/lint-imports

# headless Chromium for the report tests (tests/test_reports.py), from Debian where it is missing
browser:
	@command -v chromium >/dev/null || { S=$$([ "$$(id -u)" = 0 ] || echo sudo); $$S apt-get update -qq && \
		DEBIAN_FRONTEND=noninteractive $$S apt-get install -y -qq chromium >/dev/null; }
	@chromium --version

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_tmatrix.py
	$(BIN)/python benchmarks/bench_iterative.py
	$(BIN)/python benchmarks/bench_fmm.py
	$(BIN)/python benchmarks/bench_fdtd.py
	$(BIN)/python benchmarks/bench_control.py
	$(BIN)/python benchmarks/bench_learning.py
	$(BIN)/python benchmarks/bench_shapes.py

clean:
	rm -rf $(VENV) results .pytest_cache
