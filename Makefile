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

demo: venv
	$(HOPPER) limit-cycle --paper
	$(HOPPER) optimise --paper

bench: venv
	$(PY) bench/model.py
	$(PY) bench/optimise.py

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache
