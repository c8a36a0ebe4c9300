# Two commands: `make demo` runs the paper's experiment, `make test` runs the fast tier of the test
# suite (minutes, between edits); `make test-all` runs the whole suite (`make test` then `make test-slow`).
# Both create .venv at the repo root on first use and install the project into it.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# uv installs exactly the versions and hashes of uv.lock; it lives in its own small environment
UV_HOME := .uv
UV := $(UV_HOME)/bin/uv
SYNC := UV_PROJECT_ENVIRONMENT=$(VENV) UV_PYTHON_DOWNLOADS=never $(UV) sync --locked --python $(PYTHON)

.PHONY: install demo test test-slow test-all lint bench bench-scale bench-identify bench-twin clean docs docs-serve lock

$(UV): uv-bootstrap.txt
	test -x $(UV_HOME)/bin/python || $(PYTHON) -m venv $(UV_HOME)
	$(UV_HOME)/bin/python -m pip install --quiet --require-hashes -r uv-bootstrap.txt
	touch $(UV)

$(STAMP): pyproject.toml uv.lock $(UV)
	$(SYNC) --quiet --extra test --extra docs
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/fosc-mj run --metrics runs/paper_experiment.json --save runs/paper_experiment.rrd --plot runs/paper_experiment.png

test: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow"

# the soak, browser, wheel, interrupt, Ray, golden, notebook and accuracy tests (tens of seconds each)
test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

test-all: $(STAMP)
	$(BIN)/python -m pytest -q

# import-linter checks the installed layout: controllers/ and viz/ staged under fosc_mj/ as the wheel maps them
lint: $(STAMP)
	$(BIN)/ruff check .
	rm -rf build/lint && mkdir -p build/lint && cp -r fosc_mj build/lint/ && cp -r controllers viz models build/lint/fosc_mj/
	cd build/lint && ../../$(BIN)/lint-imports ../../importlinter.ini

clean:
	rm -rf $(VENV) $(UV_HOME) build dist *.egg-info runs site

bench: $(STAMP)
	$(BIN)/python -m benchmarks.bench --json runs/bench.json

bench-scale: $(STAMP)
	$(BIN)/python -m benchmarks.scale --json runs/scale.json

bench-identify: $(STAMP)
	$(BIN)/python -m benchmarks.identify --json runs/identify.json --docs docs/identify.md

bench-twin: $(STAMP)
	$(BIN)/python -m benchmarks.twin --trials 100 --json runs/twin.json --docs docs/identify.md

# the documentation site (mkdocs, material theme) into site/; --strict fails on any warning. The
# demo figures are drawn first (docs/generated/), the notebook executes while the site builds.
# Open site/index.html, or `make docs-serve` for http://127.0.0.1:8000
docs: $(STAMP)
	RERUN_ANALYTICS=0 $(BIN)/python -m fosc_mj.teaching.demos --figures docs > /dev/null
	RERUN_ANALYTICS=0 NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

docs-serve: docs
	$(BIN)/python -m http.server --bind 127.0.0.1 --directory site 8000

# after a change of the dependency ranges in pyproject.toml: re-resolve uv.lock (then commit it)
lock: $(UV)
	$(UV) lock --python $(PYTHON)
