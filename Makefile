# rlstudy: make demo | make test | make lint | make test-slow | make bench
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install demo test lint typecheck test-slow bench clean

$(STAMP): pyproject.toml constraints.txt
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -c constraints.txt torch==2.13.0
	$(BIN)/pip install -q -c constraints.txt -e ".[dev]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	@run=$$($(BIN)/rlstudy train ppo CartPole-v1 --steps 100000 --set train.eval_every=20000) && \
	$(BIN)/rlstudy evaluate $$run --episodes 20 && \
	$(BIN)/rlstudy plot $$run >/dev/null && \
	echo "learning curve: $$run/plots/learning_curve.png" && \
	echo $$run

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

typecheck: $(STAMP)
	$(BIN)/mypy

# the suite in one process per core (pytest-xdist); each test keeps its own tmp folder
test: lint typecheck
	$(BIN)/python -m pytest -q -n auto

# learning checks budgeted in environment steps, and the long smoke matrix (Atari games x env
# paths, MuJoCo): about 13 minutes here
test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow tests

# side by side with Stable-Baselines3 and Tianshou (bench-only dependencies); about 3 hours on 2 quiet cores
bench: $(STAMP)
	$(BIN)/pip install -q -c constraints.txt -e ".[bench]"
	$(BIN)/python benchmarks/bench_cartpole.py
	$(BIN)/python benchmarks/bench_atari.py
	$(BIN)/python benchmarks/bench_continuous.py
	$(BIN)/python benchmarks/bench_halfcheetah.py --libs rlstudy sb3 tianshou
	$(BIN)/python benchmarks/bench_peers.py

clean:
	rm -rf $(VENV) runs .pytest_cache .mypy_cache .ruff_cache
