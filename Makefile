# Two commands do all the set-up: `make demo` and `make test`.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
DEMO_STAMP := $(VENV)/.installed-demo

.PHONY: demo test test-all lint format bench validation docs mutation wheel-check clean

$(PY):
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "need $(PYTHON) on PATH (or make PYTHON=python3)"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

# The demo needs the core and the video extra only (no torch, ray or docs tools).
$(DEMO_STAMP): $(PY) pyproject.toml constraints.txt
	$(PY) -m pip install --quiet -c constraints.txt -e ".[video]"
	@touch $(DEMO_STAMP)

# Everything else (the tests, the benchmark, the docs) needs every extra.
$(STAMP): $(PY) pyproject.toml constraints.txt
	$(PY) -m pip install --quiet -c constraints.txt torch==2.13.0
	$(PY) -m pip install --quiet -c constraints.txt -e ".[rl,rl-jax,benchmark,ray,tune,video,dev,docs]"
	@touch $(STAMP) $(DEMO_STAMP)

demo: $(DEMO_STAMP)
	$(PY) -m ortho_gym.demo

test: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m pytest -m "not slow" -q

test-all: $(STAMP)
	$(PY) -m pytest -q

lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

validation: $(STAMP)
	$(PY) -m ortho_gym.validation

docs: $(STAMP)
	$(PY) -m ortho_gym.site docs
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict

mutation: $(STAMP)
	$(PY) tools/mutation.py

# Build the wheel, install it (core only) into a fresh $(PYTHON) venv in a temporary directory
# and run examples/quickstart.py and `ortho-gym list` from outside the repository.
wheel-check: $(PY)
	$(PY) tools/check_wheel.py --python $(PYTHON)

bench: $(STAMP)
	$(PY) benchmarks/model_functions.py
	$(PY) benchmarks/reference_build.py
	$(PY) benchmarks/step_cost.py --all

clean:
	rm -rf $(VENV) build site *.egg-info .pytest_cache .ruff_cache .mutation
