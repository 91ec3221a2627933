# `make test` and `make run` work from a fresh clone: they create .venv and install first.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
# The default job: DAC-AC learning dm_control finger-spin in 20k steps (the cheaper torso_heads
# critic with a 4-member ensemble: about 5 minutes on 2 idle CPU cores). `python -m framework`
# alone runs the paper's full settings (1M steps).
RUN_ARGS ?= algo=dac_ac env=finger_spin critic.backbone=torso_heads critic.ensemble=4 total_steps=20000 \
	warmup_steps=2000 eval_every=2500 eval_episodes=5

.PHONY: install test run docs gpu-check clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e ".[dev]"
	touch $@

install: $(VENV)/.installed

# The studies' tests (tests/ablations, and tests/cluster on the SLURM test cluster, mostly waiting on workers and
# jobs), the figure scripts' (tests/paper_figures, whose tests run studies too), the offline datasets', the command
# line's and the benchmark's (most of them processes started and waited on) run in a pytest process of their own
# beside the rest, so the two cores share the suite. At 5b87091 (2026-12-24, AMD EPYC, nothing else running) the
# rest took 932 s and the second process, then without tests/test_cli.py and tests/bench, 640 s; those two took
# about 15% of the rest's time at fb37551. Their report follows the main one. That process alone starts the
# PostgreSQL server.
SECOND = tests/ablations tests/cluster tests/paper_figures tests/datasets tests/test_cli.py tests/bench
test: install
	@$(PY) -m pytest -p no:cacheprovider $(SECOND) > .studies-tests.log 2>&1 & studies=$$!; \
	$(PY) -m pytest $(addprefix --ignore=,$(SECOND)); rest=$$?; \
	wait $$studies; status=$$?; echo "== $(SECOND) (a process of their own)"; \
	cat .studies-tests.log; exit $$(( rest || status ))

run: install
	$(PY) -m framework $(RUN_ARGS)

# The documentation site into docs/site/ (open docs/site/index.html; search works from the files), warnings as errors.
docs: install
	NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs build --strict -f docs/mkdocs.yml

# The CUDA path checked in one go (.ci/gpu_check, about 8 minutes); without CUDA one line, exit 0.
gpu-check: install
	PYTHON=$(PY) .ci/gpu_check

clean:
	rm -rf $(VENV) runs multirun outputs docs/site
