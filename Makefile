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

# torch through pip, whose configuration on these machines finds the CPU wheel on disk; the rest through uv,
# which installs the same packages in about half pip's time (fresh venvs, no cache, 2026-12-24, AMD EPYC,
# load 3: 175 s with pip alone, 92 s with uv), and pip again wherever uv cannot install them.
$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q uv || echo "uv did not install: pip installs the rest"
	$(VENV)/bin/uv pip install -q --python $(PY) -e ".[dev]" || $(PY) -m pip install -q -e ".[dev]"
	touch $@

install: $(VENV)/.installed

# The studies' tests (tests/ablations, and tests/cluster on the SLURM test cluster, mostly waiting on workers and
# jobs), the figure scripts' (tests/paper_figures, whose tests run studies too), the offline datasets' and the
# benchmark's run in a pytest process of their own beside the rest, so the two cores share the suite. At a883476
# (2026-12-24, AMD EPYC, quiet) the rest took 619 s and this one 628 s. Their report follows the main one. That
# process alone starts the PostgreSQL server.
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
	$(PY) -m docs.config_reference
	NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs build --strict -f docs/mkdocs.yml

# The CUDA path checked in one go (.ci/gpu_check, about 8 minutes); without CUDA one line, exit 0.
gpu-check: install
	PYTHON=$(PY) .ci/gpu_check

clean:
	rm -rf $(VENV) runs multirun outputs docs/site
