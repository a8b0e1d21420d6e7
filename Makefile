# The two commands of the README: `make demo` and `make test`.  Each does all
# set-up on a fresh machine (virtual environment, install, PoCL) first.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
SOURCES := pyproject.toml $(wildcard lrt_cl/*.py kernels/*.cl kernels/*.h)

.PHONY: demo test test-full bench clean

$(STAMP): $(SOURCES)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet ".[pocl,test,distributed]"
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/lrt-cl demo --out results/demo

test: $(STAMP)
	$(PY) -m pytest -q -ra

test-full: $(STAMP)
	LRT_CL_FULL=1 $(PY) -m pytest -q -ra

bench: $(STAMP)
	$(PY) experiments/bench_reference.py

clean:
	rm -rf $(VENV) build *.egg-info
