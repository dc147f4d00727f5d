# Two set-up commands: `make demo` and `make test`; each creates .venv when it is missing.
# The venv holds the extras all, test and scale (Ray, for tests/train/test_rllib.py: about
# 530 MB more than all + test); `pip install -e .[all]` alone stays without Ray.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench lint format clean

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[all,test,scale]'
	touch $(STAMP)

demo: $(STAMP)
	MUJOCO_GL=egl $(BIN)/dragons demo

test: $(STAMP)
	MUJOCO_GL=egl $(BIN)/python -m pytest -n 2 tests

bench: $(STAMP)
	$(BIN)/dragons bench --json results/bench.json

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) build *.egg-info firmware_model/_build envs/_build host/_build
