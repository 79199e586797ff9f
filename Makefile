# EneAD: every target installs what it needs into .venv first (idempotently), so on a fresh
# machine `make reproduce` and `make test` are the only two set-up commands.

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.enead-installed
# The suite runs on both cores (pytest-xdist, 2 worker processes: libsumo's one simulation per
# process holds); --dist loadfile keeps a test file on one worker, so its module fixtures are
# built once. `PYTEST_WORKERS=0 make test` runs it in one process.
PYTEST_WORKERS ?= 2
PYTEST := $(PY) -m pytest -n $(PYTEST_WORKERS) --dist loadfile
PYTEST_ONE := $(PY) -m pytest  # benchmarks: pytest-benchmark turns itself off under xdist

.DEFAULT_GOAL := help
.PHONY: help install lock lint test test-full smoke bench reproduce reproduce-full reproduce-smoke clean

help: ## Show the targets
	@grep -hE '^[a-zA-Z_-]+:.*## ' $(MAKEFILE_LIST) | \
		awk 'BEGIN {FS = ":.*## "}; {printf "  \033[36m%-16s\033[0m %s\n", $$1, $$2}'

# Editable install in setuptools' "compat" mode: the default PEP 660 editable install hides
# namespace packages from Hydra 1.3's plugin scan (hydra issues #2359, #3252).
$(STAMP): pyproject.toml setup.py requirements/constraints.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -c requirements/constraints.txt \
		--config-settings editable_mode=compat -e ".[dev]"
	@touch $(STAMP)

install: $(STAMP) ## Create .venv and install EneAD with its pinned dependencies

lock: ## Re-resolve the whole dependency set in one pip call and rewrite the constraints file
	rm -rf .venv-lock && $(PYTHON) -m venv .venv-lock
	.venv-lock/bin/pip install --quiet ".[dev]"
	{ echo "# Resolved dependency set for EneAD (pip constraints file), produced by \`make lock\`."; \
	  echo "# nuscenes-devkit pins numpy < 2, so the whole set is resolved in one pip call."; \
	  .venv-lock/bin/pip freeze --exclude-editable | grep -v '^enead'; } > requirements/constraints.txt
	rm -rf .venv-lock

lint: $(STAMP) ## ruff over src/ and tests/
	$(PY) -m ruff check src tests
	$(PY) -m ruff format --check src tests

test: $(STAMP) ## Fast test suite (excludes `slow`); CI runs this
	$(PYTEST) -m "not slow and not benchmark"

test-full: $(STAMP) ## Every test, slow ones included
	$(PYTEST) -m "not benchmark"

smoke: $(STAMP) ## Every experiment at CI size (+smoke=ci)
	$(PYTEST) tests/test_experiments_smoke.py

bench: $(STAMP) ## Performance benchmarks (figures go to docs/performance.md by hand, with the command)
	$(PYTEST_ONE) -m benchmark --benchmark-only --benchmark-columns=min,median,mean,rounds

reproduce: $(STAMP) ## The whole EneAD pipeline on the embedded world -> reports/default/report.md
	$(PY) -m enead.reproduce

reproduce-full: $(STAMP) ## The same plus the encoder, tuning-study, 5-seed RL tables, 300 routes end to end and 50 per requirement (about 8.5 h)
	$(PY) -m enead.reproduce --full

reproduce-smoke: $(STAMP) ## The same pipeline at CI size (a few minutes) -> reports/smoke/
	$(PY) -m enead.reproduce --smoke

clean: ## Remove build outputs and caches (keeps .venv)
	rm -rf build dist src/*.egg-info .pytest_cache .ruff_cache outputs multirun
