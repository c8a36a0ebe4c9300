# Two commands: `make demo` runs the paper's experiment, `make test` runs the test suite.
# Both create .venv at the repo root on first use and install the project into it.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install demo test lint bench clean docs

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/fosc-mj run --metrics runs/paper_experiment.json --save runs/paper_experiment.rrd --plot runs/paper_experiment.png

test: $(STAMP)
	$(BIN)/python -m pytest -q

# import-linter checks the installed layout: controllers/ and viz/ staged under fosc_mj/ as the wheel maps them
lint: $(STAMP)
	$(BIN)/ruff check .
	rm -rf build/lint && mkdir -p build/lint && cp -r fosc_mj build/lint/ && cp -r controllers viz models build/lint/fosc_mj/
	cd build/lint && ../../$(BIN)/lint-imports ../../importlinter.ini

clean:
	rm -rf $(VENV) build dist *.egg-info runs

bench: $(STAMP)
	$(BIN)/python -m fosc_mj.study.bench --json runs/bench.json

# the documentation site (mkdocs, material theme) into site/; --strict fails on any warning
DOCS_STAMP := $(VENV)/.docs-installed
$(DOCS_STAMP): $(STAMP) pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[docs]"
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict
