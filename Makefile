# dexgrip: the two commands of the README are `make demo` and `make test`.
# Both set up what is missing first (tools/setup_env.py is idempotent and fast
# when nothing changed).

VENV      := .venv
PY        := $(VENV)/bin/python
export AMENT_PREFIX_PATH := $(CURDIR)/$(VENV)
export PATH := $(CURDIR)/$(VENV)/bin:$(PATH)
export PYTHONDONTWRITEBYTECODE := 1
export MPLBACKEND := Agg
# The skin's matrix products are tiny: a second BLAS thread only spins on the other core.
export OPENBLAS_NUM_THREADS := 1

.PHONY: setup demo test test-core test-nodes test-graph fuzz faults figures lint clean

setup:
	@python3 tools/setup_env.py

demo: setup
	@$(PY) -m dexgrip_ros.demo

test: setup
	@$(PY) -m pytest

test-core: setup
	@$(PY) -m pytest test/core

test-nodes: setup
	@$(PY) -m pytest test/nodes

test-graph: setup
	@$(PY) -m pytest test/graph

# The fuzz tier at full size: 10 000 hostile messages per topic and requests per
# service for every node (make test runs a fast seeded subset of the same tests).
fuzz: setup
	@DEXGRIP_FUZZ_N=10000 $(PY) -m pytest test/fuzz

# Every figure under docs/figures/ from the code (dexgrip figures; minutes: it reruns the
# experiments and evaluations behind them).
figures: setup
	@$(PY) -m dexgrip_ros.cli figures

# Every fault case (make test skips the ones marked slow): nodes killed and stopped
# mid-lift, the launcher's respawn, full and read-only disks, DDS delays and drops.
faults: setup
	@DEXGRIP_FAULTS_ALL=1 $(PY) -m pytest test/faults

lint: setup
	@$(PY) -m ruff check dexgrip_ros test tools launch

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
