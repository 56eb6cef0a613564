# namo-bt: `make test` builds .venv from nothing and runs the whole suite.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: venv test test-unit lint types imports mission bench-perf mutants clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

MUTATION_STAMP := $(VENV)/.installed-mutation

$(MUTATION_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,mutation]'
	touch $(MUTATION_STAMP)

venv: $(STAMP)

test: lint types imports
	$(PY) -m pytest -q --durations=25

# the unit tests alone (tests/unit/: no processes, no Zenoh; about 2 min)
test-unit: $(STAMP)
	$(PY) -m pytest -q tests/unit

lint: $(STAMP)
	$(VENV)/bin/ruff check namo_bt sim tests

types: $(STAMP)
	$(VENV)/bin/mypy

# the layering as import-linter contracts ([tool.importlinter] in pyproject.toml)
imports: $(STAMP)
	$(VENV)/bin/lint-imports --no-cache

mission: $(STAMP)
	$(VENV)/bin/namo-mission

bench-perf: $(STAMP)
	$(VENV)/bin/namo-bench perf --out results/perf

# Mutation testing (docs/mutation.md): mutmut over [tool.mutmut] only_mutate (estimators,
# pricing, behaviours, planning) on the unit tests (tests/unit/), one worker, niced, BLAS on one thread (the GP
# fits are 4x slower on a loaded machine otherwise); a fresh mutants/ each run.
# MUTATE narrows it to a mutant-name glob, e.g. make mutants MUTATE='namo_bt.estimators.*'
MUTATE ?=
mutants: $(MUTATION_STAMP)
	rm -rf mutants
	env -u PYTHONPATH OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 \
	    nice -n 10 $(VENV)/bin/mutmut run --max-children 1 $(if $(MUTATE),"$(MUTATE)")
	$(VENV)/bin/mutmut results | grep -v ': not checked$$' || true
	$(PY) -c "$$MUTATION_SCORE"

define MUTATION_SCORE
import collections, json, pathlib
killed = {1, 3, 24, -24, 36, 37, 152, 255}  # mutmut: test failed, pytest error, timeout, type check
count = collections.defaultdict(collections.Counter)
for meta in sorted(pathlib.Path("mutants").glob("namo_bt/**/*.py.meta")):
    for code in json.loads(meta.read_text())["exit_code_by_key"].values():
        if code is None or code == 34:
            continue  # not run (outside MUTATE) or skipped
        status = "killed" if code in killed else "survived" if code == 0 else "no tests" if code in (5, 33) else "other"
        count[meta.parts[2]][status] += 1
        count["all"][status] += 1
for name, c in count.items():
    total = sum(c.values())
    print(f"{name:12s} killed {c['killed']}/{total} = {100.0 * c['killed'] / total:.1f}%  survived {c['survived']}  no tests {c['no tests']}  other {c['other']}")
endef
export MUTATION_SCORE

clean:
	rm -rf $(VENV) build *.egg-info mutants
