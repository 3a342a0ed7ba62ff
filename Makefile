# Two commands from a fresh clone: `make test` and `make demo`. Both set up .venv first
# (idempotent: the install re-runs only when pyproject.toml changes) and make sure
# Graphviz's `dot` is on the PATH.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
DEV    := $(VENV)/.dev-installed

.PHONY: setup test demo study bench figures lint typecheck graphviz mona clean

setup: $(STAMP) graphviz

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	@touch $(STAMP)

# ruff and mypy, pinned in the `dev` extra; re-installed when the main install is.
$(DEV): $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,dev]'
	@touch $(DEV)

graphviz:
	@command -v dot >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	    echo "installing Graphviz (apt-get install -y graphviz)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq graphviz >/dev/null; \
	  else \
	    echo "Graphviz's 'dot' is missing: run 'sudo apt-get install -y graphviz', then 'make' again" >&2; exit 1; \
	  fi; }

mona:
	@command -v mona >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq mona >/dev/null; \
	  else \
	    echo "MONA is missing: run 'sudo apt-get install -y mona'" >&2; exit 1; \
	  fi; }

test: setup
	$(PY) -m pytest

# tlkit demo refuses an existing non-empty folder; make demo replaces its own output whole.
demo: setup
	$(VENV)/bin/tlkit demo --force

# The ablation study (learners/studies/ablation.toml) on local processes: tlkit-study/report.md.
# Re-running skips the cells already complete.
study: setup
	$(VENV)/bin/tlkit sweep learners/studies/ablation.toml -o tlkit-study

bench: setup mona
	$(PY) -m pip install --quiet -e '.[test,bench]'
	$(PY) benchmarks/robustness.py
	$(PY) benchmarks/automata.py
	$(PY) benchmarks/learners.py
	$(PY) benchmarks/verify.py
	$(PY) benchmarks/sweep.py

lint: setup $(DEV)
	$(VENV)/bin/ruff check .

# mypy on the four packages (configured in pyproject.toml's [tool.mypy]).
typecheck: setup $(DEV)
	$(PY) -m mypy

figures: setup
	$(PY) docs/figures.py

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis .mypy_cache .ruff_cache tlkit-demo tlkit-study
