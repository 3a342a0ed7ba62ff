# Two commands from a fresh clone: `make test` and `make demo`. Both set up .venv first from
# the lock (idempotent: the install re-runs only when requirements/lock.txt or pyproject.toml
# changes) and make sure Graphviz's `dot` is on the PATH.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
# Where PyTorch's CPU wheel lies (requirements/torch-cpu.in)
TORCH_WHEELS ?= /opt/wheels

.PHONY: setup setup-sb3 lock test demo study bench figures lint typecheck graphviz mona clean

setup: $(STAMP) graphviz

# Every package comes from requirements/lock.txt (exact versions and hashes), so a fresh clone
# installs the same tree whatever the registries publish later; tlkit itself is installed
# editable on top, with no dependency resolution of its own. `make lock` refreshes the lock.
$(STAMP): requirements/lock.txt pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --require-hashes --no-deps -r requirements/lock.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	$(PY) -m pip check
	@touch $(STAMP)

# Re-resolve every dependency (all extras, Python 3.11) to today's newest releases that
# pyproject.toml's ranges admit, with hashes. Run on purpose, then commit the lock with the
# test run that passed on it. uv resolves in seconds and writes pip's format, so installing
# needs only pip.
lock:
	$(PYTHON) -m pip install --quiet uv==0.13.15
	$(PYTHON) -m uv pip compile pyproject.toml requirements/build.in \
	  --extra test --extra dask --extra dev --extra bench --extra optuna --extra onnx \
	  --python-version 3.11 --generate-hashes --no-header -o requirements/lock.txt
	$(PYTHON) -m uv pip compile pyproject.toml requirements/build.in --all-extras \
	  -c requirements/lock.txt -c requirements/torch-cpu.in --find-links $(TORCH_WHEELS) \
	  --python-version 3.11 --generate-hashes --no-header -o requirements/lock-sb3.txt

# Stable-Baselines3 and PyTorch's CPU build (about 1 GB installed), a step of its own from
# requirements/lock-sb3.txt, which repeats lock.txt's versions for everything else.
STAMP_SB3 := $(VENV)/.installed-sb3
setup-sb3: $(STAMP_SB3)

$(STAMP_SB3): $(STAMP) requirements/lock-sb3.txt
	$(PY) -m pip install --quiet --require-hashes --no-deps --find-links $(TORCH_WHEELS) -r requirements/lock-sb3.txt
	$(PY) -m pip check
	@touch $(STAMP_SB3)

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

# Both cores (pytest-xdist): each test to whichever worker is free, but the tests of a file that builds a
# fixture once (the demo's run, a Dask cluster) on one worker (tests/conftest.py); `-n 0` in PYTEST_ARGS runs
# in one process.
test: setup setup-sb3
	$(PY) -m pytest -n auto --dist loadgroup $(PYTEST_ARGS)

# tlkit demo refuses an existing non-empty folder; make demo replaces its own output whole.
demo: setup
	$(VENV)/bin/tlkit demo --force

# The ablation study (learners/studies/ablation.toml) on local processes: tlkit-study/report.md.
# Re-running skips the cells already complete.
study: setup
	$(VENV)/bin/tlkit sweep learners/studies/ablation.toml -o tlkit-study

bench: setup mona
	$(PY) benchmarks/robustness.py
	$(PY) benchmarks/automata.py
	$(PY) benchmarks/learners.py
	$(PY) benchmarks/verify.py
	$(PY) benchmarks/sweep.py

lint: setup
	$(VENV)/bin/ruff check .

# mypy on the four packages (configured in pyproject.toml's [tool.mypy]).
typecheck: setup
	$(PY) -m mypy

figures: setup
	$(PY) docs/figures.py

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis .mypy_cache .ruff_cache tlkit-demo tlkit-study
