# smokenav: `make bench` and `make test` work on a fresh machine with only Python 3.11.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
REPORT ?= reports/out
PYTEST_ARGS ?=
SUITE ?= default
JOBS ?= $(shell $(PYTHON) -c "import os; print(os.cpu_count() or 1)")
# the tests run in parallel on every core (pytest-xdist; work stealing, so the few slow diagnosis cases
# do not leave a core idle at the end); TEST_JOBS=0 runs them in one process
TEST_JOBS ?= $(JOBS)
PERF_THRESHOLD ?= 25%
PERF_STORAGE ?= file://.benchmarks
PERF_ARGS = bench --benchmark-only --benchmark-columns=min,median,max,rounds -p no:cacheprovider \
	--benchmark-storage=$(PERF_STORAGE)

.PHONY: test bench perf perf-baseline perf-check install clean help

help:
	@echo "make bench   create $(VENV), install, run the default suite, write the report to $(REPORT)/"
	@echo "make test    create $(VENV) if missing, install, run the tests (TEST_JOBS=$(TEST_JOBS) processes)"
	@echo "make perf    run the pytest-benchmark suites in bench/"
	@echo "make perf-baseline   store a performance baseline (.benchmarks/)"
	@echo "make perf-check      fail if a benchmark's median is PERF_THRESHOLD ($(PERF_THRESHOLD)) slower than the baseline"

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet -e '.[dev]'
	@echo "compiling the numba kernels into their cache (once; later runs load them)"
	$(PY) -c "from smokenav.algorithms.kernels import warmup; warmup()"
	$(PY) -c "from smokenav.diagnose.icp import warmup; warmup()"
	@touch $@

install: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest $(if $(filter 0,$(TEST_JOBS)),,-n $(TEST_JOBS) --dist worksteal) $(PYTEST_ARGS)

# The default suite (SUITE=quick for a two-minute one), then the report; an interrupted run resumes.
bench: $(STAMP)
	$(VENV)/bin/smokenav bench $(SUITE) -o $(REPORT)/results --jobs $(JOBS)
	$(VENV)/bin/smokenav report $(REPORT)/results -o $(REPORT)
	@echo "report: $(REPORT)/index.html"

perf: $(STAMP)
	$(PY) -m pytest $(PERF_ARGS) $(PYTEST_ARGS)

perf-baseline: $(STAMP)
	$(PY) -m pytest $(PERF_ARGS) --benchmark-save=baseline $(PYTEST_ARGS)

perf-check: $(STAMP)
	$(PY) -m pytest $(PERF_ARGS) --benchmark-compare --benchmark-compare-fail=median:$(PERF_THRESHOLD) $(PYTEST_ARGS)

clean:
	rm -rf $(VENV) $(REPORT) build *.egg-info .pytest_cache .benchmarks
