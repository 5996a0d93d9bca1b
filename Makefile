# make run        set up, then run the quick default study into runs/
# make test       set up, then the tests (not the slow ones)
# make test-all   set up, then all tests, slow ones included
# make setup      Debian packages + .venv + editable install (scripts/setup.sh)
# Variables: CONFIG (default quick), ARGS (more `constrict run` arguments),
#            PYTEST_ARGS (more pytest arguments), TEST_WORKERS (pytest-xdist workers,
#            default 2: one per core; a test file stays on one worker, so its
#            module fixtures are built once; TEST_WORKERS=0 runs in this process).
PY := .venv/bin/python
CONFIG ?= quick
ARGS ?=
PYTEST_ARGS ?=
TEST_WORKERS ?= 2
XDIST = $(if $(filter 0,$(TEST_WORKERS)),,-n $(TEST_WORKERS) --dist loadfile)
# one BLAS thread per process beside the workers: OpenBLAS's default starts a thread per core in every
# process (measured on one test file with another job on the machine: 100x the involuntary context
# switches, 8x the system time, 1.5x the wall time of one thread)
THREADS = $(if $(filter 0,$(TEST_WORKERS)),,OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1)

.PHONY: setup run test test-all list clean-runs

setup:
	@bash scripts/setup.sh

run: setup
	$(PY) -m constrict.cli run $(CONFIG) $(ARGS)

list: setup
	@$(PY) -m constrict.cli list

test: setup
	$(THREADS) $(PY) -m pytest -q $(XDIST) $(PYTEST_ARGS)

test-all: setup
	$(THREADS) $(PY) -m pytest -q -m "" $(XDIST) $(PYTEST_ARGS)

clean-runs:
	rm -rf runs
