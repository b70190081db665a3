# hopper-rrt: `make demo` and `make test` are all the set-up a fresh machine needs.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
HOPPER := $(VENV)/bin/hopper
STAMP  := $(VENV)/.installed

.PHONY: venv test test-fast demo bench clean

venv: $(STAMP)

# torch==2.13.0 is pinned in pyproject.toml: its CPU wheel lies on this machine's disk.
$(STAMP): pyproject.toml
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --upgrade pip
	$(VENV)/bin/pip install --quiet -e '.[test]'
	touch $(STAMP)

test: venv
	$(PY) -m pytest

test-fast: venv
	$(PY) -m pytest -m "not slow"

# The whole pipeline on the embedded defaults (local Ray, sqlite:///hopper.db):
# limit cycles, the main job, training + Fig. 5 validation, the paper's planning scenarios.
demo: venv
	$(HOPPER) limit-cycle --paper
	$(HOPPER) optimise --paper
	$(HOPPER) train
	$(HOPPER) scenarios

bench: venv
	$(PY) bench/model.py
	$(PY) bench/optimise.py
	$(PY) bench/policy.py
	$(PY) bench/plan.py

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache
