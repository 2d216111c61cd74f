# Two commands do all the set-up on a fresh machine with Python >= 3.10:
#   make demo   creates .venv if missing, installs, runs the main job
#   make test   same set-up, runs the whole test suite
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test install bench lint clean

$(PY):
	$(PYTHON) -m venv $(VENV)

$(STAMP): $(PY) pyproject.toml
	@echo "installing rbs-hsd and its dependencies into $(VENV) (once; 1-2 min, quiet)"
	$(PY) -m pip install --quiet --upgrade pip
	@# the editable install's notice "Editable installation. Please be careful with folders
	@# in your working directory ..." is setuptools' note on every flat-layout editable
	@# install, not a problem of this package: filtered by its text, nothing else is
	PYTHONWARNINGS="ignore:Editable installation" $(PY) -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/rbs-hsd demo $(DEMO_ARGS)

test: $(STAMP)
	$(PY) -m pytest -n 2 --dist loadgroup -q $(PYTEST_ARGS)

bench: $(STAMP)
	$(PY) benchmarks/bench_loads.py
	$(PY) benchmarks/bench_hydraulics.py
	$(PY) benchmarks/bench_lqg.py
	$(PY) benchmarks/bench_sweep.py
	$(PY) benchmarks/bench_controllers.py
	$(PY) benchmarks/bench_platform.py
	$(PY) benchmarks/bench_mpc.py
	$(PY) benchmarks/bench_leg_move.py
	$(PY) benchmarks/bench_compile.py

lint: $(STAMP)
	$(VENV)/bin/ruff check .

clean:
	rm -rf $(VENV) build *.egg-info
