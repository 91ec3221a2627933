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
# jobs), the figure scripts' (tests/paper_figures, whose tests run studies too), the offline datasets' and the
# benchmark's run in a pytest process of their own beside the rest, so the two cores share the suite. At 65314db
# (2026-12-24, AMD EPYC, only a 50 s docs test beside it), with tests/test_cli.py here too, the rest took 770 s
# and this one 918 s, so test_cli went back. Their report follows the main one. That process alone starts the
# PostgreSQL server.
SECOND = tests/ablations tests/cluster tests/paper_figures tests/datasets tests/bench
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
