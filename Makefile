# rad-wrappers: every target sets itself up (virtualenv, packages, Rust build).
#   make demo   - the main job: `rad bench` on its built-in default (the demo suite, docs/bench.md)
#   make test   - cargo tests of the core, then pytest
#   make bench  - the benchmark ratios recorded in docs/benchmarks.md

SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
PYTHON ?= python3
RUST_SRC := $(shell find rust -name '*.rs' -o -name Cargo.toml) Cargo.toml pyproject.toml
PYTEST_ARGS ?=

.PHONY: demo test test-rust test-py bench build venv clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

# Runtime and test dependencies, read from pyproject.toml (one source of truth).
$(VENV)/.deps: pyproject.toml | $(PY)
	$(PY) -c "import tomllib; p = tomllib.load(open('pyproject.toml', 'rb'))['project']; print('\n'.join(p['dependencies'] + p['optional-dependencies']['dev'] + ['maturin>=1.9.4,<2']))" > $(VENV)/requirements.txt
	$(PY) -m pip install --quiet -r $(VENV)/requirements.txt
	touch $@

# The Rust extension, built in place into rad_wrappers/ and installed editable.
$(VENV)/.build: $(RUST_SRC) $(VENV)/.deps
	VIRTUAL_ENV=$(abspath $(VENV)) $(VENV)/bin/maturin develop --release --quiet
	touch $@

venv: $(VENV)/.deps
build: $(VENV)/.build

demo: build
	$(VENV)/bin/rad bench

test-rust:
	cargo test -p rad-core -p rad-highway --quiet

test-py: build
	$(PY) -m mypy.stubtest rad_wrappers._core
	$(PY) -m mypy rad_wrappers
	$(PY) -m pytest -q $(PYTEST_ARGS)

test: test-rust test-py

bench: build
	$(PY) -m rad_wrappers.bench

clean:
	rm -rf $(VENV) target rad_wrappers/_core*.so
