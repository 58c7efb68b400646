# landair: the two quick-start commands are `make run` and `make test`; both set everything up.
SHELL := /bin/bash
.DEFAULT_GOAL := help
ENV := source scripts/env.sh &&

.PHONY: help setup run test lint bench experiments lock clean

help:
	@echo 'make run          full land-air mission with both controllers, recorded, with a report'
	@echo 'make test         the whole test suite (lint, unit, node and system tests)'
	@echo 'make bench        benchmarks under bench/'
	@echo 'make experiments  the paper experiments (SPEC section 5)'
	@echo 'make setup        only the environment and the colcon build (idempotent)'

setup:
	@bash scripts/setup_env.sh

run: setup
	@$(ENV) python -m landair_bringup.run $(RUN_ARGS)

test: setup
	@$(ENV) python -m pytest $(PYTEST_ARGS)

lint: setup
	@$(ENV) flake8 src tests bench scripts && echo '[lint] flake8: clean'

bench: setup
	@$(ENV) python bench/run_all.py $(BENCH_ARGS)

experiments: setup
	@$(ENV) python -m landair_bringup.experiments $(EXPERIMENT_ARGS)

# Re-pin requirements.lock from requirements.in in a throw-away venv (needs the registries).
lock:
	@bash scripts/lock.sh

clean:
	rm -rf build install log
