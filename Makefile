# gearnet — the README's two commands are `make train` and `make test`.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
DATA ?= datasets/simulated/default.h5

.PHONY: setup train test test-full bench data results tensorboard lint clean

setup: $(STAMP)

# torch==2.13.0 first: on these machines it is a CPU wheel on local disk; a bare `torch` pulls several GB of CUDA.
$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found (set PYTHON=...)"; exit 1; }
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

data: $(STAMP)
	@if [ -f $(DATA) ]; then echo "$(DATA) exists"; else $(VENV)/bin/gearnet simulate --out $(DATA); fi

train: $(STAMP)
	$(PY) train.py

test: $(STAMP)
	$(PY) -m pytest -q -m "not slow"

test-full: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) benchmarks/run.py $(BENCH)

results: $(STAMP)
	bash scripts/results.sh

tensorboard: $(STAMP)
	$(VENV)/bin/tensorboard --logdir logs

lint: $(STAMP)
	$(VENV)/bin/ruff check gearnet tests train.py benchmarks

clean:
	rm -rf $(VENV) .pytest_cache
