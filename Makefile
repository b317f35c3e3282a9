# The two commands a newcomer needs: `make demo` and `make test`. Both install from the lock file
# (requirements.lock: the exact versions that passed, made by `make lock`); pyproject.toml keeps
# the ranges for people installing vlmplan into their own environment, and `make test-latest` runs
# the same suite against the newest versions those ranges allow.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
LOCK := requirements.lock
STAMP_CORE := $(VENV)/.stamp-core
STAMP_ALL := $(VENV)/.stamp-all
LATEST := .venv-latest
# torch's CPU build; an unpinned torch pulls a multi-GB CUDA build
TORCH := torch==2.13.0

.PHONY: demo test suite test-latest lock bench clean-venv

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q -c $(LOCK) --upgrade pip

$(STAMP_CORE): pyproject.toml $(LOCK) | $(BIN)/python
	$(BIN)/pip install -q -c $(LOCK) -e .
	touch $@

$(STAMP_ALL): pyproject.toml $(LOCK) | $(BIN)/python
	$(BIN)/pip install -q -c $(LOCK) $(TORCH)
	$(BIN)/pip install -q -c $(LOCK) -e '.[all]'
	touch $@ $(STAMP_CORE)

demo: $(STAMP_CORE)
	$(BIN)/vlmplan demo --out out/demo

test: $(STAMP_ALL)
	$(MAKE) --no-print-directory suite BIN=$(BIN)

# the suite itself, with the interpreter of BIN: pytest, then the notebooks (nbval, small mode)
suite:
	$(BIN)/python -m pytest -q tests
	VLMPLAN_SMALL=1 $(BIN)/python -m pytest --nbval-lax notebooks -p no:cacheprovider -q

# the same suite in .venv-latest, installed from pyproject's ranges at their newest (no lock)
test-latest:
	test -x $(LATEST)/bin/python || $(PY) -m venv $(LATEST)
	$(LATEST)/bin/python -m pip install -q --upgrade pip
	$(LATEST)/bin/pip install -q $(TORCH)
	$(LATEST)/bin/pip install -q --upgrade --upgrade-strategy eager -e '.[all]'
	$(LATEST)/bin/pip freeze --all --exclude-editable > $(LATEST)/versions.txt
	$(MAKE) --no-print-directory suite BIN=$(LATEST)/bin

# regenerate requirements.lock: a fresh venv from pyproject's ranges, frozen (run `make test` after,
# and commit the lock only if it passes). torch is written without its +cpu local version, which
# PEP 440 lets `torch==2.13.0` match on machines that have the CPU build
lock:
	rm -rf .venv-lock
	$(PY) -m venv .venv-lock
	.venv-lock/bin/python -m pip install -q --upgrade pip
	.venv-lock/bin/pip install -q $(TORCH)
	.venv-lock/bin/pip install -q '.[all]'
	{ echo "# vlmplan's locked environment (Linux x86-64, CPython 3.11): the exact versions that passed"; \
	  echo "# make test. The lock: used as a pip constraints file by make demo / make test; regenerate: make lock"; \
	  .venv-lock/bin/pip freeze --all --exclude vlmplan | sed 's/^torch==\(.*\)+cpu$$/torch==\1/'; } > $(LOCK).tmp
	mv $(LOCK).tmp $(LOCK)
	rm -rf .venv-lock build

bench: $(STAMP_CORE)
	$(BIN)/vlmplan bench all

clean-venv:
	rm -rf $(VENV) $(LATEST) .venv-lock
