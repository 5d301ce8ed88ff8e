# balancectl — every target that needs Python depends on `setup`, so each works first on a fresh machine.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.DEFAULT_GOAL := help
.PHONY: help setup test demo docs lint bench bench-engines bench-demo bench-scorecard clean browser

help: ## list the targets
	@grep -E '^[a-zA-Z_-]+:.*## ' $(MAKEFILE_LIST) | awk 'BEGIN{FS=":.*## "}{printf "  %-8s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml setup.py balancectl/controllers/_momentum_kernel.c balancectl/sim/_state_kernel.c balancectl/sim/_bullet_capi.c balancectl/sim/_state_convert.h balancectl/_buffers.h plugins/balancectl-tsid/pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --upgrade --quiet pip
	$(BIN)/pip install --quiet -e '.[dev,video,pandas,rlv]'
	# the TSID baseline, a plug-in package (controller.type tsid, through its entry point)
	$(BIN)/pip install --quiet --no-deps -e ./plugins/balancectl-tsid
	touch $(STAMP)

setup: $(STAMP) browser ## make .venv and install balancectl with its dev and test extras

# Debian packages some tests use: chromium (the browser tests, tests/test_replay.py and
# tests/test_report.py, look at pages with it headless) and hdf5-tools (tests/test_log_repair.py
# checks the repair's superblock against h5clear). Installed with apt when root; otherwise a
# message, and those tests skip saying how.
browser: ## install Debian's chromium and hdf5-tools for the tests that use them (needs root)
	@if command -v chromium >/dev/null 2>&1 && command -v h5clear >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium hdf5-tools; \
	else \
		echo "note: chromium or hdf5-tools is missing and this is not root: the browser tests and"; \
		echo "      the h5clear check will be skipped. As root: apt-get install -y chromium hdf5-tools"; \
	fi

test: setup ## run the whole test suite (one worker per core, longest files first: tests/conftest.py)
	$(BIN)/pytest -q -n auto --dist loadfile

demo: setup ## the main job: reproduce the papers' figures into results/demo/, then the docs with its verdicts
	$(BIN)/python -m balancectl.demo
	$(MAKE) --no-print-directory docs

docs: setup ## the documentation site -> results/docs/index.html (warnings are errors)
	$(BIN)/python -m sphinx -W --keep-going -q -b html docs results/docs

lint: setup ## ruff check + format check, mypy on the package
	$(BIN)/ruff check balancectl tests benchmarks
	$(BIN)/ruff format --check balancectl tests benchmarks
	$(BIN)/mypy balancectl

bench: setup ## performance figures -> results/bench.json
	$(BIN)/python -m benchmarks.bench

bench-engines: setup ## local processes vs a local Dask cluster for 2-8 runs -> results/bench_engines.json
	$(BIN)/python -m benchmarks.engines

bench-demo: setup ## make demo cold (--fresh) and warm (run cache), both engines and PyBullet alone -> results/bench_demo.json
	$(BIN)/python -m benchmarks.demo

bench-scorecard: setup ## the default suite's scorecard for 4 controllers cold and warm -> results/bench_scorecard.json
	$(BIN)/python -m benchmarks.scorecard

clean: ## remove the venv and generated results
	rm -rf $(VENV) results/*/ results/bench.json results/bench_engines.json results/bench_demo* results/bench_scorecard*
