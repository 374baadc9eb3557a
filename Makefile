# granmix: the two commands a user needs are `make demo` and `make test`.
# Both run `setup` first; setup is idempotent and only does work that is missing.

SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.setup-stamp
# Debian packages the project needs on the machine: the DEM engine (with Open MPI),
# and the libraries VTK needs to render snapshots without a display.
APT_PACKAGES := liggghts openmpi-bin libgl1 libegl1 libosmesa6 libxrender1
CORES ?= 2
# The API reference and the docs pages (Sphinx; warnings are errors), built into build/docs/html.
DOCS_BUILD := build/docs
SPHINX := $(BIN)/python -m sphinx -W --keep-going -q -b html docs $(DOCS_BUILD)/html

.PHONY: setup system-packages demo test slurm-test check docs golden bench bench-retire clean

setup: system-packages $(STAMP)

system-packages:
	@missing=""; for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "setup: installing Debian packages:$$missing"; \
	  SUDO=""; [ "$$(id -u)" = 0 ] || SUDO=sudo; \
	  $$SUDO apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends $$missing; \
	fi
	@command -v liggghts >/dev/null || { echo "setup: liggghts is still missing after apt-get" >&2; exit 1; }

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[all]'
	touch $(STAMP)

# The workflow's default profile (profiles/default/config.yaml: keep going past a failed
# case, rerun incomplete jobs, show a failed job's log) applies by itself.
demo: setup
	$(BIN)/snakemake --cores $(CORES)

# Type checks, the docs build and the workflow's formatting first (seconds), then the
# suite with the real engine. `$(BIN)/snakefmt .` formats the Snakefile and the rule files.
test: setup
	$(BIN)/python -m mypy
	$(SPHINX)
	$(BIN)/snakefmt --check .
	$(BIN)/python -m pytest

slurm-test: setup
	$(BIN)/python -m pytest -m slurm

check: setup
	$(BIN)/python -m mypy

docs: setup
	$(SPHINX)
	@echo "docs: $(DOCS_BUILD)/html/index.html"

golden: setup
	$(BIN)/python -m tests.regenerate_golden

# bench/retire.py runs 40 cm heaps for hours: `make bench-retire` runs it on its own.
bench: setup
	for b in $(filter-out bench/retire.py,$(wildcard bench/*.py)); do $(BIN)/python $$b || exit 1; done

bench-retire: setup
	$(BIN)/python bench/retire.py

clean:
	rm -rf $(VENV) .snakemake results runs
