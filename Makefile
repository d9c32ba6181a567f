# Quickstart targets; both create .venv on first use.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: repro test lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

repro: $(STAMP)  ## run the whole pipeline (dvc repro) on the built-in dataset
	$(BIN)/dvc repro   # stage commands find .venv themselves (stages/python)

test: $(STAMP)  ## run the test suite
	$(BIN)/python -m pytest -n auto   # one worker per core (pytest-xdist)

lint: $(STAMP)  ## ruff and the import-linter contracts
	$(BIN)/ruff check src tests stages benchmarks
	$(BIN)/lint-imports

bench: $(STAMP)  ## the benchmarks (benchmarks/run.py), as ratios on this machine
	$(BIN)/python benchmarks/run.py

clean:
	rm -rf $(VENV)
