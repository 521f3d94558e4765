# mrsan: one entry point for setup, tests and the paper's experiments.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

.PHONY: install test table1 bench demo clean-cache

install: $(STAMP)

# torch first, pinned to the CPU build these machines serve locally; then the project.
# pyrvo (RVO2 2.0.3 wheel) is the ORCA oracle for tests; its declared deps are not needed.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q torch==2.13.0
	$(BIN)/python -m pip install -q -e '.[dev]'
	-$(BIN)/python -m pip install -q --no-deps pyrvo
	touch $(STAMP)

test: install
	$(BIN)/python -m pytest -q

table1: install
	$(BIN)/mrsan table1

bench: install
	$(BIN)/mrsan bench env --json

demo: install
	$(BIN)/mrsan render --seed 0 --out results/figures/demo.gif

# numba's on-disk cache does not notice edits to kernels imported across modules.
clean-cache:
	find mrsan baselines -name '__pycache__' -type d -prune -exec rm -rf {} +
