# hopper-rrt: `make demo` and `make test` are all the set-up a fresh machine needs.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
HOPPER := $(VENV)/bin/hopper
STAMP  := $(VENV)/.installed

.PHONY: venv test test-heavy test-fast fuzz demo bench docs deploy-test screenshots clean

venv: $(STAMP)

# torch==2.13.0 is pinned in pyproject.toml: its CPU wheel lies on this machine's disk.
$(STAMP): pyproject.toml
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --upgrade pip
	$(VENV)/bin/pip install --quiet -e '.[test]'
	$(PY) -m workers.kernels  # the numba kernels into their cache once (about 20 s): no first plan or job compiles them
	touch $(STAMP)

# Two processes (pytest-xdist), a test file each at a time: most of the suite's time is spent waiting on
# Ray, served APIs and `hopper` subprocesses, so the second process fills it. TEST_WORKERS=0: one process.
# Files in the order tests/conftest.py gives (the end-to-end ones first); xdist's default would sort them by
# their number of tests, which put one-test files of minutes (the compose stack) at the end.
TEST_WORKERS ?= 2
test: venv
	$(PY) -m pytest -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder --durations=40

# The tests make test leaves out (tests/heavy.py: tens of seconds to minutes each, each repeating what a cheaper
# test of the suite checks): the paper table's c* on all 7 fixed points, the compose stack as local processes, ...
test-heavy: venv
	$(PY) -m pytest -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder --heavy -m heavy --durations=20

test-fast: venv
	$(PY) -m pytest -m "not slow"

# Schemathesis with every operation's full count (200 examples on SQLite, 50 on Postgres; make test runs fewer).
fuzz: venv
	HOPPER_FUZZ_FULL=1 $(PY) -m pytest -n $(TEST_WORKERS) --dist loadfile tests/service/api/test_schemathesis.py \
		tests/service/api/test_schemathesis_postgres.py

# The whole pipeline on the embedded defaults (local Ray, sqlite:///hopper.db): limit cycles, the
# main job, training + Fig. 5 validation, the paper's planning scenarios, and a plan executed
# against pushes with the policy closing the loop (then replaying its controls open loop).
demo: venv
	$(HOPPER) limit-cycle --paper
	$(HOPPER) optimise --paper
	$(HOPPER) train
	$(HOPPER) scenarios
	$(HOPPER) execute --from 2,1.3 --to 5,1.3 --push-sigma 0.3 --trials 50
	$(HOPPER) execute --from 2,1.3 --to 5,1.3 --push-sigma 0.3 --trials 50 --controller open-loop

# Each writes its table to stdout (docs/results/NAME.md keeps the last run, with notes on it).
bench: venv
	$(PY) -m bench.model
	$(PY) -m bench.optimise --keep bench/.work
	$(PY) -m bench.coverage
	$(PY) -m bench.policy --paper-db sqlite:///bench/.work/paper.db --dense-db sqlite:///bench/.work/dense.db
	$(PY) -m bench.plan --db sqlite:///bench/.work/paper.db
	$(PY) -m bench.load --db sqlite:///bench/.work/paper.db
	$(PY) -m bench.robustness --db sqlite:///bench/.work/dense.db
	$(PY) -m bench.resources --db sqlite:///bench/.work/paper.db

# The pages written from the code (settings, the CLI's errors: tools/gendocs.py), then the static site in
# site/, strict: a broken link or anchor fails the build. Open site/index.html; nothing loads from the network.
docs: venv
	$(PY) -m tools.gendocs
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --quiet

# Not part of `make test` (it takes minutes): the compose stack built from Debian's packages and
# brought up in Docker here, used through its API, checked and taken down (deploy/deploy-test.sh).
deploy-test:
	bash deploy/deploy-test.sh

# The pictures of docs/usage/dashboard.md, written by the dashboard's browser tests (tests/service/ui/test_pages.py, test_terrain_pages.py).
screenshots: venv
	HOPPER_SCREENSHOTS=docs/screenshots $(PY) -m pytest -q tests/service/ui/test_pages.py -k every_page
	HOPPER_SCREENSHOTS=docs/screenshots $(PY) -m pytest -q tests/service/ui/test_terrain_pages.py

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache site
