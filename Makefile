# gearnet — the README's two commands are `make train` and `make test`.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# `make train`: monitoring each unit of the degradation histories against its own baseline
# (docs/monitoring.md); `make train TRAIN_ARGS=` runs train.py's own default, the paper's six-class
# diagnosis, and any overrides go here too (`make train TRAIN_ARGS="task=detection model=svm"`).
TRAIN_ARGS ?= task=monitor data=histories

.PHONY: setup train test test-full bench data results tensorboard lint clean

setup: $(STAMP)

# One line per step; pip's own output goes to $(SETUP_LOG) and is shown (without the
# "Location ... is ignored" notes of this machine's pip config) only if a step fails.
SETUP_LOG := $(VENV)/setup.log
define pip_step
	@echo "[setup $(1)] $(2)"
	@$(PY) -m pip install -q $(3) >>$(SETUP_LOG) 2>&1 || { grep -v "is ignored: it is neither a file nor a directory" $(SETUP_LOG) | tail -n 40; echo "error: setup step '$(2)' failed; full log: $(SETUP_LOG)"; exit 1; }
endef

# torch==2.13.0 first: on these machines it is a CPU wheel on local disk; a bare `torch` pulls several GB of CUDA.
$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found (set PYTHON=...)"; exit 1; }
	@echo "[setup 1/5] virtual environment $(VENV) ($(PYTHON))"
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@: > $(SETUP_LOG)
	$(call pip_step,2/5,pip (upgrade),--upgrade pip)
	$(call pip_step,3/5,torch==2.13.0 (CPU build; takes a minute),torch==2.13.0)
	$(call pip_step,4/5,gearnet and its dev tools (editable install),-e '.[dev]')
	@echo "[setup 5/5] compiling the contact solver and the ANFIS kernels once (numba cache; about two minutes)"
	@$(VENV)/bin/gearnet warmup >>$(SETUP_LOG) 2>&1 || { tail -n 40 $(SETUP_LOG); echo "error: setup step 'gearnet warmup' failed; full log: $(SETUP_LOG)"; exit 1; }
	@touch $(STAMP)
	@echo "[setup] done: $(VENV) (pip log: $(SETUP_LOG))"

# The default store's name carries a hash of its settings (configs/data/simulated.yaml).
data: $(STAMP)
	@DATA=$$($(PY) -c 'from gearnet.config import compose; print(compose([]).data.path)'); \
	if [ -f "$$DATA" ]; then echo "$$DATA exists"; else $(VENV)/bin/gearnet simulate --out "$$DATA"; fi

train: $(STAMP)
	$(PY) train.py $(TRAIN_ARGS)

test: $(STAMP)
	$(PY) -m pytest -q -m "not slow"

test-full: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) benchmarks/run.py $(BENCH)

results: $(STAMP)
	bash scripts/results.sh
	$(PY) scripts/readme_results.py logs/results docs/results.md README.md

tensorboard: $(STAMP)
	$(VENV)/bin/tensorboard --logdir logs

lint: $(STAMP)
	$(VENV)/bin/ruff check gearnet tests train.py benchmarks scripts

clean:
	rm -rf $(VENV) .pytest_cache
