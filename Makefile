# The two commands of the README. Each creates/refreshes the virtual environment at .venv
# from this repository's own files, then runs.
PY ?= python3
VENV := .venv
STAMP := $(VENV)/.installed

.PHONY: reproduce test test-fast bench docs lint clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q -e '.[test]'
	$(VENV)/bin/python -m compileall -q railmr_mj controllers  # bytecode, as pip writes for a wheel
	$(VENV)/bin/railmr compile  # numba's kernels, once per install (~80 s), not on the first run
	touch $(STAMP)

reproduce: $(STAMP)
	@echo "railmr reproduce: about 50 s on 2 cores (measured 48 s; a fresh install first spends about 110 s compiling the kernels, railmr compile)"
	$(VENV)/bin/railmr reproduce --out out/reproduction

# Test tiers (markers registered in pyproject.toml). `test` runs every test, the README's and
# CI's command (.ci/run); `test-fast` skips the ones marked `slow` (whole reproductions and
# validations, real subprocesses and signals, process pools, Dask clusters, long damper loops)
# for the edit-test loop. Both run on every core (pytest-xdist; worksteal: an idle worker takes
# tests from a busy one, measured 226 s against 251 s with the default) and print the 15 slowest,
# with one BLAS thread per worker as `railmr` runs (railmr_mj/apps/launch.py).
test: $(STAMP)
	OPENBLAS_NUM_THREADS=1 $(VENV)/bin/python -m pytest -q -n auto --dist worksteal --durations=15

test-fast: $(STAMP)
	OPENBLAS_NUM_THREADS=1 $(VENV)/bin/python -m pytest -q -n auto --dist worksteal --durations=15 -m "not slow"

# One BLAS thread, as `railmr` runs (railmr_mj/apps/launch.py), unless the caller sets it.
bench: export OPENBLAS_NUM_THREADS ?= 1
bench: $(STAMP)
	$(VENV)/bin/python benchmarks/bench_engines.py --engines analytic,mujoco
	$(VENV)/bin/python benchmarks/bench_controllers.py
	$(VENV)/bin/python benchmarks/bench_solve_ivp.py
	$(VENV)/bin/python benchmarks/bench_batch.py
	$(VENV)/bin/python benchmarks/bench_profile.py
	$(VENV)/bin/python benchmarks/bench_sweep.py
	$(VENV)/bin/python benchmarks/bench_compare.py
	$(VENV)/bin/python benchmarks/bench_reproduce.py
	$(VENV)/bin/python benchmarks/bench_damper_fit.py
	$(VENV)/bin/python benchmarks/bench_full_vehicle.py
	$(VENV)/bin/python benchmarks/bench_damper_step.py
	$(VENV)/bin/python benchmarks/bench_long_run.py

# The documentation site (docs/, mkdocs.yml) into site/; any warning fails the build.
DOCS_STAMP := $(VENV)/.installed-docs
$(DOCS_STAMP): $(STAMP)
	$(VENV)/bin/pip install -q -e '.[test,docs]'
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict

lint: $(STAMP)
	$(VENV)/bin/ruff check .

clean:
	rm -rf $(VENV) build site *.egg-info
