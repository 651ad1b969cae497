PYTHON ?= python3
VENV ?= .venv
PY = $(VENV)/bin/python
PIP = $(PY) -m pip
PYTEST_ARGS ?=

# torch is pinned to the exact release whose CPU wheel lies on disk; installing it
# first keeps pip from resolving torch itself (which would pull a huge CUDA build).
TORCH_PIN ?= torch==2.13.0

.PHONY: install system-deps train test test-all lint bench clean

$(VENV)/.installed: pyproject.toml
	@if [ ! -x $(VENV)/bin/python ]; then $(PYTHON) -m venv $(VENV); fi
	$(PIP) install --upgrade pip
	$(PIP) install "$(TORCH_PIN)"
	$(PIP) install -e ".[dev]"
	touch $@

# espeak-ng and wordnet-base, where the machine allows (see the script); never fails.
system-deps:
	@bash scripts/system-deps.sh

install: $(VENV)/.installed system-deps

train: install
	$(PY) -m findrl.train +experiment=dqn_warm

test: install
	$(PY) -m pytest -n 2 $(PYTEST_ARGS)

test-all: install
	$(PY) -m pytest -n 2 -m '' $(PYTEST_ARGS)

lint: install
	$(PY) -m ruff check . && $(PY) -m ruff format --check .

bench: install
	@set -e; for f in bench/*.py; do \
		[ -e "$$f" ] || { echo "no bench/*.py"; break; }; \
		echo "== $$f"; $(PY) "$$f"; \
	done

# Removes the venv and caches; keeps outputs/ and multirun/.
clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache build dist *.egg-info .coverage htmlcov
	find . -path ./outputs -prune -o -path ./multirun -prune -o \
		-type d -name __pycache__ -prune -exec rm -rf {} +
