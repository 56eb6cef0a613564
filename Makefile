# namo-bt: `make test` builds .venv from nothing and runs the whole suite.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: venv test lint types mission bench-perf clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

venv: $(STAMP)

test: lint types
	$(PY) -m pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check namo_bt sim tests

types: $(STAMP)
	$(VENV)/bin/mypy

mission: $(STAMP)
	$(VENV)/bin/namo-mission

bench-perf: $(STAMP)
	$(VENV)/bin/namo-bench perf --out results/perf

clean:
	rm -rf $(VENV) build *.egg-info
