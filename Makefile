# `make repro` runs the whole pipeline; `make test` runs the test suite. Both set up .venv first.
VENV := .venv
export PATH := $(CURDIR)/$(VENV)/bin:$(PATH)

.PHONY: setup repro test lint bench

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml scripts/setup.sh
	bash scripts/setup.sh
	touch $@

repro: setup
	dvc repro

test: setup
	python -m pytest

lint: setup
	ruff check . && ruff format --check .

bench: setup
	for name in sound world agent record pipeline; do python -m benchmarks.$$name; done
