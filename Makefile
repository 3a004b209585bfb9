# `make reproduce` and `make test` set everything up on a fresh clone, then run.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
RL_STAMP := $(VENV)/.installed-rl
OUT    ?= results
# the installer of the pinned base install (the rl extra goes through pip, see setup-rl)
UV_VERSION := 0.9.5

.PHONY: setup setup-rl reproduce test test-rl test-fast lint format bench clean lock

setup: $(STAMP)

$(STAMP): requirements.lock pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check uv==$(UV_VERSION)
	# bytecode written at install: every later start reads it (even where PYTHONDONTWRITEBYTECODE is set)
	$(BIN)/uv pip install --quiet --compile-bytecode --python $(BIN)/python -r requirements.lock
	$(BIN)/uv pip install --quiet --python $(BIN)/python --no-deps -e .
	$(BIN)/python -m compileall -q src
	touch $(STAMP)

# the optional extra `rl` (PPO: stable-baselines3 and the CPU build of PyTorch), pinned; through pip
setup-rl: $(RL_STAMP)

$(RL_STAMP): $(STAMP) requirements-rl.lock
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -r requirements-rl.lock
	touch $(RL_STAMP)

reproduce: $(STAMP)
	$(BIN)/mintorque reproduce --out $(OUT)

lint: $(STAMP)
	$(BIN)/ruff check src tests examples
	$(BIN)/ruff format --check src tests examples
	$(BIN)/mypy src

format: $(STAMP)
	$(BIN)/ruff format src tests examples
	$(BIN)/ruff check --fix src tests examples

test: lint
	OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 $(BIN)/python -m pytest -n auto --dist loadfile --durations=20

# the checks that need the rl extra (a short PPO training among them)
test-rl: setup-rl
	$(BIN)/python -m pytest -m rl --durations=10

test-fast: $(STAMP)
	OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 $(BIN)/python -m pytest -n auto --dist loadfile -m "not slow"

bench: $(STAMP)
	$(BIN)/mintorque bench

# regenerate the pinned lock file from pyproject.toml's ranges (needs the network)
lock:
	rm -rf .lockenv && $(PYTHON) -m venv .lockenv
	.lockenv/bin/pip install --quiet --disable-pip-version-check -e '.[dev]'
	.lockenv/bin/pip freeze --exclude-editable | grep -v '^-e' > requirements.lock
	rm -rf .lockenv

clean:
	rm -rf $(VENV) results runs .pytest_cache .mypy_cache .ruff_cache
