# balancectl — every target that needs Python depends on `setup`, so each works first on a fresh machine.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.DEFAULT_GOAL := help
.PHONY: help setup test demo lint bench bench-engines clean browser

help: ## list the targets
	@grep -E '^[a-zA-Z_-]+:.*## ' $(MAKEFILE_LIST) | awk 'BEGIN{FS=":.*## "}{printf "  %-8s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml setup.py balancectl/controllers/_momentum_kernel.c balancectl/sim/_state_kernel.c balancectl/sim/_bullet_capi.c balancectl/sim/_state_convert.h balancectl/_buffers.h
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --upgrade --quiet pip
	$(BIN)/pip install --quiet -e '.[dev,video,pandas,rlv]'
	touch $(STAMP)

setup: $(STAMP) browser ## make .venv and install balancectl with its dev and test extras

# The browser tests (tests/test_replay.py, tests/test_report.py) look at pages with Debian's
# headless chromium. Installed with apt when root; otherwise a message, and those tests skip.
browser: ## install Debian's chromium for the browser tests (needs root)
	@if command -v chromium >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; \
	else \
		echo "note: chromium is not installed and this is not root: the browser tests will be"; \
		echo "      skipped. Install it as root: apt-get install -y chromium"; \
	fi

test: setup ## run the whole test suite
	$(BIN)/pytest -q

demo: setup ## the main job: reproduce the papers' figures into results/demo/
	$(BIN)/python -m balancectl.demo

lint: setup ## ruff check + format check, mypy on the package
	$(BIN)/ruff check balancectl tests benchmarks
	$(BIN)/ruff format --check balancectl tests benchmarks
	$(BIN)/mypy balancectl

bench: setup ## performance figures -> results/bench.json
	$(BIN)/python -m benchmarks.bench

bench-engines: setup ## local processes vs a local Dask cluster for 2-8 runs -> results/bench_engines.json
	$(BIN)/python -m benchmarks.engines

clean: ## remove the venv and generated results
	rm -rf $(VENV) results/*/ results/bench.json results/bench_engines.json
