# `make test` and `make run` work from a fresh clone: they create .venv and install first.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
# The default job: DecQN_N learning cartpole swing-up, about 8 minutes on 2 CPU cores.
RUN_ARGS ?= algo=decqn env=cartpole_swingup total_steps=30000 warmup_steps=2000 eval_every=5000 eval_episodes=5

.PHONY: install test run clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e ".[dev]"
	touch $@

install: $(VENV)/.installed

test: install
	$(PY) -m pytest

run: install
	$(PY) -m framework $(RUN_ARGS)

clean:
	rm -rf $(VENV) runs multirun outputs
