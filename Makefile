# Two commands: `make demo` runs the paper's experiment, `make test` runs the test suite.
# Both create .venv at the repo root on first use and install the project into it.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install demo test lint bench clean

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

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) build dist *.egg-info runs

bench: $(STAMP)
	$(BIN)/python -m fosc_mj.study.bench --json runs/bench.json
